"""A sweep's dry run as a table (``rbcflow.plan``): every point's estimated cost, and the totals."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

    from rbcflow.study.spec import Sweep


def plan_table(
    spec: Sweep, workers: int | None, threads_per_run: int, measure_speed: bool
) -> pd.DataFrame:
    """One row per point (its load, mu_m, time acceleration, estimated steps and core-hours at
    the reference speed); ``attrs`` the totals, the wall time on ``workers`` runs at once and
    on 64, and with ``measure_speed`` this machine's speed against the reference."""
    import pandas as pd

    from rbcflow.study.coordinator import default_workers

    rows = [
        {
            "point": p.name,
            "setup": p.setup,
            "load": p.config["load"]["strength"],
            "sigma_Pa": p.sigma_Pa,
            "mu_m": p.config["cell"]["mu_m"],
            "time_acceleration": p.config["numerics"]["time_acceleration"],
            "est_steps": p.est_steps,
            "max_steps": p.max_steps,
            "est_core_h": p.est_core_s / 3600.0,
            "max_core_h": p.max_core_s / 3600.0,
        }
        for p in spec.points
    ]
    table = pd.DataFrame(rows)
    runs = workers or default_workers(threads_per_run)
    table.attrs.update(
        est_core_h=spec.est_core_hours,
        max_core_h=spec.max_core_hours,
        wall_h=spec.wall_hours(runs, threads_per_run),
        wall_h_64=spec.wall_hours(64),
    )
    if measure_speed:
        from rbcflow.driver.speed import speed_factor

        table.attrs["speed_factor"] = speed_factor(threads_per_run)[0]
    return table
