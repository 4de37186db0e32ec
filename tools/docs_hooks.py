"""MkDocs hook: the configuration reference, generated from rbcflow.config at build time.

A page asks for a generated block with a marker comment on a line of its own:

- ``<!-- rbcflow:config-keys -->``: a table of every key (`rbcflow.config.describe_schema` for
  the key, unit, default and allowed values, `SCHEMA` for the description, `LOAD_STRENGTH` and
  `DEFAULT_BOX` for what depends on the setup, `parse_config` for the defaults it resolves);
- ``<!-- rbcflow:default-toml -->``: the embedded default, `DEFAULT_TOML`, verbatim.

Nothing of the schema is copied into the docs, so the site cannot disagree with the code. A
marker the hook does not know, or a table that misses a key of `all_keys()`, fails the build.
Run ``python tools/docs_hooks.py`` to print the table.
"""

from __future__ import annotations

import re
from typing import Any

MARKER = re.compile(r"^<!-- rbcflow:([a-z-]+) -->$", re.MULTILINE)


def _number(value: float) -> str:
    return f"{value:g}"


def _with_unit(value: Any, unit: str) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    return f"{_number(value)} {unit}".strip()


def _cell(text: str) -> str:
    # A table cell: "|" would split it.
    return text.replace("|", "\\|")


def config_keys_markdown() -> str:
    """Return the Markdown table of every configuration key, from the schema itself."""
    from rbcflow import config as c

    embedded = c.tomllib.loads(c.DEFAULT_TOML)  # tomllib, or tomli on Python 3.10
    resolved = {s: c.parse_config(_minimal(s)) for s in c.SETUPS}
    stretch = resolved["stretch"]

    rows = [
        "| key | unit | default | allowed | embedded default | meaning |",
        "|---|---|---|---|---|---|",
    ]
    seen = []
    for key, unit, default, allowed in c.describe_schema():
        seen.append(key)
        section, _, name = key.partition(".")
        spec = c.SCHEMA[section][name] if name else None
        doc = spec.doc if spec is not None else "the load: " + ", ".join(c.SETUPS)
        unit_text = unit or "-"
        if spec is not None and spec.kind == "int":
            allowed = f"integer, {allowed}"
        if key == "load.strength":
            # unit and range depend on the setup
            unit_text = ", ".join(f"{u} ({s})" for s, (u, *_rest) in c.LOAD_STRENGTH.items())
            allowed = "; ".join(
                f"{s}: > {_number(lo)} and <= {_number(hi)} {u}"
                for s, (u, lo, hi, _what) in c.LOAD_STRENGTH.items()
            )
            doc = "; ".join(f"{what} ({s})" for s, (_u, _lo, _hi, what) in c.LOAD_STRENGTH.items())
        elif key == "box.size":
            default = "; ".join(
                f"{s}: " + " x ".join(f"{x * 1e6:g}" for x in resolved[s].box.size) + " um"
                for s in c.SETUPS
            )
            allowed = (
                "three lengths > 0; the disc's directions longer than the cell diameter, the "
                "third longer than its thickness"
            )
        elif key == "cell.kalpha":
            ratio = stretch.cell.kalpha / stretch.cell.kS
            default = f"{_number(ratio)} kS (kalpha_ratio x kS)"
            doc += "; give it or cell.kalpha_ratio, not both"
        elif key == "cell.kalpha_ratio":
            default = _number(stretch.cell.kalpha / stretch.cell.kS)
        elif spec is not None and spec.kind == "quantity" and spec.default is not None:
            default = _with_unit(spec.default, spec.unit)
        if spec is not None and spec.kind == "choice":
            allowed = ", ".join(spec.choices)
        emb = _embedded(embedded, section, name)
        rows.append(
            "| "
            + " | ".join(
                _cell(x) for x in (f"`{key}`", unit_text, str(default), allowed, emb, doc or "")
            )
            + " |"
        )
    missing = sorted(set(c.all_keys()) - set(seen))
    if missing:
        raise RuntimeError(f"describe_schema() misses keys of all_keys(): {missing}")
    return "\n".join(rows) + "\n"


def _minimal(setup: str) -> dict[str, Any]:
    # The smallest valid configuration of a setup: what parse_config resolves by itself.
    from rbcflow.config import LOAD_STRENGTH

    _unit, _lo, hi, _what = LOAD_STRENGTH[setup]
    return {"setup": setup, "load": {"strength": hi / 10}}


def _embedded(embedded: dict[str, Any], section: str, name: str) -> str:
    if not name:
        value = embedded.get(section)
    else:
        value = embedded.get(section, {}).get(name)
    return "" if value is None else f"`{value}`" if isinstance(value, str) else _number(value)


def default_toml_markdown() -> str:
    """Return the embedded default configuration as a TOML code block."""
    from rbcflow.config import DEFAULT_TOML

    return "```toml\n" + DEFAULT_TOML + "```\n"


GENERATORS = {"config-keys": config_keys_markdown, "default-toml": default_toml_markdown}


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace each ``<!-- rbcflow:NAME -->`` marker with its generated block."""

    def expand(match: re.Match[str]) -> str:
        name = match.group(1)
        if name not in GENERATORS:
            from mkdocs.exceptions import PluginError

            raise PluginError(f"{page.file.src_path}: unknown generated block {name!r}")
        return GENERATORS[name]()

    return MARKER.sub(expand, markdown)


if __name__ == "__main__":
    print(config_keys_markdown())
