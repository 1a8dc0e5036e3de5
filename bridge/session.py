"""One SUMO simulation per process, started and always closed by a context manager.

The command line is built by a pure function (``sumo_command``) so that a test can check it without
starting SUMO. libsumo is the default backend; TraCI over a socket is available for comparison.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

from sumo_scenarios.netbuild import sumo_binary

STEP_S = 0.1
CAR_FOLLOW_MODEL = "IDM"
"""Car-following model of the released (SUMO-driven) vehicles that have no vType of their own in the
recording (converted datasets, SUMO's built-in types), with SUMO's default parameters of a passenger
car (accel 2.6, decel 4.5 m/s², tau 1 s, minGap 2.5 m), as nuPlan's IDM agents. A vehicle recorded
with a vType of the user's keeps it, and its model."""
CAR_FOLLOW_MODELS = ("IDM", "EIDM", "Krauss", "ACC", "CACC", "W99")
"""The models one may choose instead (SUMO's --carfollow.model)."""
RANDOM_CAR_FOLLOW_MODELS = ("EIDM", "Krauss", "W99")
"""The models whose drivers draw random numbers with SUMO's default parameters (Krauss's sigma, the
driver errors of EIDM and W99), so that SUMO's seed changes a reactive episode. Measured with SUMO
1.28: the same reactive episode under seeds 0, 1 and 2 gives three results with these, one with IDM,
ACC and CACC."""


@dataclass(frozen=True)
class SumoOptions:
    """What a run may change on the SUMO command line; the evaluation options are fixed."""

    seed: int = 0
    step_s: float = STEP_S
    begin_s: float = 0.0
    car_follow_model: str = CAR_FOLLOW_MODEL
    fcd_file: Path | None = None
    extra_args: tuple[str, ...] = field(default_factory=tuple)
    additional_files: tuple[Path, ...] = ()
    """The recording's own SUMO additional files (traffic-light programs, vTypes: sumo_scenarios.sumo_config)."""


def sumo_command(net_file: str | Path, options: SumoOptions, binary: str = "sumo") -> list[str]:
    """The SUMO command line for an evaluation run.

    Fixed: collisions are only reported (the bridge scores them itself), with no minimum gap and also
    inside junctions, and vehicles are never teleported, so that stuck is measured.
    """
    cmd = [
        binary,
        "--net-file", str(net_file),
        "--seed", str(int(options.seed)),
        "--step-length", f"{options.step_s:g}",
        "--begin", f"{options.begin_s:.3f}",
        "--collision.action", "warn",
        "--collision.mingap-factor", "0",
        "--collision.check-junctions", "true",
        "--time-to-teleport", "-1",
        "--carfollow.model", options.car_follow_model,
        "--no-step-log", "true",
        "--no-warnings", "true",
        "--duration-log.disable", "true",
    ]
    if options.additional_files:
        cmd += ["--additional-files", ",".join(str(f) for f in options.additional_files)]
    if options.fcd_file is not None:
        cmd += ["--fcd-output", str(options.fcd_file)]
    cmd += list(options.extra_args)
    return cmd


def fcd_time_range(fcd_file: str | Path) -> tuple[float, float]:
    """The first and last time step of a SUMO FCD file."""
    import xml.etree.ElementTree as ET

    first = last = None
    for _, el in ET.iterparse(fcd_file, events=("end",)):
        if el.tag == "timestep":
            last = float(el.get("time"))
            first = last if first is None else first
        el.clear()
    if first is None:
        raise ValueError(f"{fcd_file}: no time step in the FCD output")
    return first, last


def write_replay_config(path: str | Path, net_file: str | Path, fcd_file: str | Path, step_s: float) -> Path:
    """A .sumocfg with which SUMO's ``tools/fcdReplay.py`` plays ``fcd_file`` back frame by frame: the
    net, the FCD's first and last time as begin and end, and its step length (without it SUMO steps
    1 s and shows one frame in ten)."""
    begin, end = fcd_time_range(fcd_file)
    path = Path(path)
    path.write_text(
        "<configuration>\n"
        f'    <input><net-file value="{Path(net_file).resolve()}"/></input>\n'
        f'    <time><begin value="{begin:g}"/><end value="{end:g}"/><step-length value="{step_s:g}"/></time>\n'
        "</configuration>\n")
    return path


def replay_command(config: str | Path, fcd_file: str | Path) -> str:
    """The shell command that replays ``fcd_file`` with ``config`` in sumo-gui (fcdReplay.py starts
    the binary that GUISIM_BINARY names, sumo-gui unless told: GUISIM_BINARY=sumo runs it headless)."""
    import shlex
    import sys

    import sumo  # the eclipse-sumo package: SUMO's tools

    home = Path(sumo.SUMO_HOME)
    env = f"SUMO_HOME={shlex.quote(str(home))}"
    return (f"{env} {shlex.quote(sys.executable)} {shlex.quote(str(home / 'tools' / 'fcdReplay.py'))} "
            f"-k {shlex.quote(str(Path(config).resolve()))} -f {shlex.quote(str(Path(fcd_file).resolve()))}")


_ACTIVE: list[SumoSession] = []


class SumoSession:
    """A running SUMO. ``api`` is the libsumo (or traci) module to call; SUMO closes on every exit path."""

    def __init__(self, net_file: str | Path, options: SumoOptions = SumoOptions(), backend: str = "libsumo"):
        if backend not in ("libsumo", "traci"):
            raise ValueError(f"backend must be 'libsumo' or 'traci', got {backend!r}")
        self.command = sumo_command(net_file, options, sumo_binary("sumo"))
        self.backend = backend
        self.api: ModuleType | None = None
        self.version = ""

    def __enter__(self) -> SumoSession:
        if _ACTIVE:
            raise RuntimeError("a SUMO session is already open in this process (libsumo runs one per process)")
        api = importlib.import_module(self.backend)
        api.start(self.command)
        _ACTIVE.append(self)
        self.api = api
        self.version = api.getVersion()[1]
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.api is not None:
            try:
                self.api.close()
            finally:
                self.api = None
                _ACTIVE.remove(self)
