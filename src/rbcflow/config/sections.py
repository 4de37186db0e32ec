"""The sections of a resolved configuration: one frozen dataclass per TOML table, SI floats.

Built by `rbcflow.config.parse_config` (through `RunConfig`), never by hand.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FluidConfig:
    """The ``[fluid]`` section: ``mu_out`` (Pa s), ``viscosity_ratio`` (-), ``rho`` (kg/m^3)."""

    mu_out: float
    viscosity_ratio: float
    rho: float

    @property
    def mu_in(self) -> float:
        """Viscosity of the cytoplasm, mu_out * viscosity_ratio (Pa s)."""
        return self.mu_out * self.viscosity_ratio


@dataclass(frozen=True)
class CellConfig:
    """The ``[cell]`` section: rest shape (m), moduli kS, kalpha (N/m), kB (N m), mu_m (N s/m).

    ``kalpha`` is resolved (given, or ``kalpha_ratio`` x kS, 50 kS by default).
    """

    radius: float
    C0: float
    C1: float
    C2: float
    kS: float
    kalpha: float
    kB: float
    mu_m: float
    kprime_ratio: float
    skalak_form: str
    viscosity_frame: str = "current"  # "current" | "reference" (docs/membrane.md)

    @property
    def kprime(self) -> float:
        """Spring constant k' of the standard-linear-solid Maxwell branch (N/m)."""
        return self.kprime_ratio * self.kS


@dataclass(frozen=True)
class LoadConfig:
    """The ``[load]`` section: ``strength`` in ``unit`` (N for stretch, 1/s for the flows)."""

    strength: float
    fraction: float
    unit: str  # SI unit of strength: "N" or "1/s"
    far_field: str = "instant"  # "instant" | "diffuse" (flows only)
    centring: str = "auto"  # "auto" (fourroll only) | "on" | "off"


@dataclass(frozen=True)
class BoxConfig:
    """The ``[box]`` section: ``size``, the box edge lengths (x, y, z) in m, shape (3,)."""

    size: tuple[float, float, float]


@dataclass(frozen=True)
class NumericsConfig:
    """The ``[numerics]`` section: lattice, mesh, collision, kernel and time acceleration."""

    radius_lattice: float
    tau: float
    mesh_frequency: int
    collision: str
    precision: str
    ibm_kernel: str
    classify_every: int
    # as written: a fixed a, "auto", or an adaptive range (lo, hi) (docs/units.md)
    time_acceleration: float | str | tuple[float, float]

    @property
    def adaptive_acceleration(self) -> bool:
        """Whether a is chosen during the run (rbcflow.solver.acceleration)."""
        return not isinstance(self.time_acceleration, (int, float))

    @property
    def acceleration_range(self) -> tuple[float, float]:
        """(lo, hi) of a: (a, a) when fixed, (1, 1000) for "auto"."""
        a = self.time_acceleration
        if a == "auto":
            return (1.0, 1000.0)
        if isinstance(a, tuple):
            return (float(a[0]), float(a[1]))
        return (float(a), float(a))  # type: ignore[arg-type]


@dataclass(frozen=True)
class ProtocolConfig:
    """The ``[protocol]`` section: stop criteria (-) and time limits, sample interval (s)."""

    steady_tolerance: float
    oscillation_tolerance: float
    max_load_time: float
    max_relax_time: float
    relax_threshold: float
    sample_interval: float


@dataclass(frozen=True)
class OutputConfig:
    """The ``[output]`` section: snapshot interval (s), fluid fields, checkpoint interval (s)."""

    snapshot_interval: float
    fluid_output: str
    checkpoint_interval: float
