"""A sweep's grid, its tasks and its directory's files (the part of ``pcrl.sweep`` its report reads too).

``Grid`` (envs, a preset, settings whose lists sweep them) expands to ``Task`` s, one run each;
``read_toml`` reads a sweep file, ``add_sweep_arguments`` / ``settings_from_args`` give ``pcrl sweep``
its ``--setting LIST`` flags, and ``read_sweep`` / ``read_status`` read a sweep directory's
sweep.json and status.json. ``pcrl.sweep`` runs the tasks; ``pcrl.sweep_report`` reports them.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pcrl import io as pio
from pcrl.config import SETTING_CHOICES, build_config, setting_fields
from pcrl.envs.profiles import PROFILES, get_profile

#: sweep.json's format version.
SWEEP_VERSION = 1

#: The file that holds a sweep's grid and task list.
SWEEP_FILE = "sweep.json"

#: The file that holds each task's state.
STATUS_FILE = "status.json"

#: Subdirectories of a sweep directory.
RUNS_DIR = "runs"
LOGS_DIR = "logs"
REPORT_DIR = "report"

#: Settings that name a run (``<env>-<k>d-<method>-s<seed>``); other swept settings are appended to the name.
NAME_SETTINGS = ("reward_dim", "method", "seed")

#: Settings a sweep fixes itself: every task runs without a progress bar (its log is a file).
FIXED_SETTINGS = {"progress": False}


# ---- the grid -------------------------------------------------------------------------------------


def _setting_types() -> dict[str, str]:
    # The type name (int, float, str, bool) of every flat setting.
    out = {}
    for name, (f, _, _) in setting_fields().items():
        kind = f.type if isinstance(f.type, str) else f.type.__name__
        out[name] = kind
    return out


def _convert(name: str, kind: str, value: Any) -> Any:
    # One setting value from TOML or text to the field's type; ValueError naming the setting otherwise.
    if kind == "bool":
        if isinstance(value, bool):
            return value
        text = str(value).strip().lower()
        if text in ("true", "1", "yes", "on"):
            return True
        if text in ("false", "0", "no", "off"):
            return False
        raise ValueError(f"{name}: expected true or false, got {value!r}")
    if kind == "int":
        if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
            raise ValueError(f"{name}: expected an integer, got {value!r}")
        try:
            return int(value) if not isinstance(value, str) else int(value.strip())
        except ValueError:
            raise ValueError(f"{name}: expected an integer, got {value!r}") from None
    if kind == "float":
        if isinstance(value, bool):
            raise ValueError(f"{name}: expected a number, got {value!r}")
        try:
            return float(value)
        except ValueError:
            raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not isinstance(value, str):
        raise ValueError(f"{name}: expected a string, got {value!r}")
    return value.strip()


def parse_values(name: str, text: str) -> list[Any]:
    """The values of a setting from text: a comma list (``3e-4,1e-3``); integers also take ranges (``0-4``).

    Raises ValueError naming the setting for a value of the wrong type or an unknown setting.
    """
    kinds = _setting_types()
    if name not in kinds:
        raise ValueError(f"settings: {name!r} is not a pcrl setting (see pcrl train --help)")
    kind = kinds[name]
    values: list[Any] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            raise ValueError(f"{name}: expected a comma list of values, got {text!r}")
        match = re.fullmatch(r"(\d+)-(\d+)", part) if kind == "int" else None
        if match:
            low, high = int(match.group(1)), int(match.group(2))
            if high < low:
                raise ValueError(f"{name}: expected a range LOW-HIGH with LOW <= HIGH, got {part!r}")
            values.extend(range(low, high + 1))
        else:
            values.append(_convert(name, kind, part))
    return values


@dataclass
class Grid:
    """What a sweep runs: envs, an optional preset, and settings (a list of several values sweeps one)."""

    envs: list[str]
    """Env short names (``pcrl.envs.profiles``); each is crossed with every swept setting."""
    preset: str | None = None
    """The preset of every task (None: each env's paper preset)."""
    settings: dict[str, list[Any]] = field(default_factory=dict)
    """Setting name -> its values, in the order given; one value fixes it, several sweep it."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raises ValueError for an unknown env, setting or choice, or a repeated value (the message names it)."""
        if not self.envs:
            raise ValueError("envs: expected at least one env, got none")
        for env in self.envs:
            if env not in PROFILES:
                raise ValueError(f"env: expected names among {', '.join(PROFILES)}, got {env!r}")
        if len(set(self.envs)) != len(self.envs):
            raise ValueError(f"envs: expected distinct envs, got {self.envs}")
        kinds = _setting_types()
        for name, values in list(self.settings.items()):
            if name == "env":
                raise ValueError("settings: give the envs as envs (ENV on the command line), not as the setting env")
            if name not in kinds:
                raise ValueError(f"settings: {name!r} is not a pcrl setting (see pcrl train --help)")
            if not isinstance(values, list):
                values = [values]
            if not values:
                raise ValueError(f"{name}: expected at least one value, got none")
            values = [_convert(name, kinds[name], v) for v in values]
            if name in SETTING_CHOICES:
                bad = [v for v in values if v not in SETTING_CHOICES[name]]
                if bad:
                    raise ValueError(f"{name}: expected values among {', '.join(SETTING_CHOICES[name])}, got {bad}")
            if len(set(map(repr, values))) != len(values):
                raise ValueError(f"{name}: expected distinct values, got {values}")
            self.settings[name] = values

    @property
    def axes(self) -> list[str]:
        """The swept settings (those with more than one value), in the order given."""
        return [name for name, values in self.settings.items() if len(values) > 1]

    def to_dict(self) -> dict[str, Any]:
        """The grid as JSON-ready data (sweep.json's ``grid``)."""
        settings = {k: list(v) for k, v in self.settings.items()}
        return {"envs": list(self.envs), "preset": self.preset, "settings": settings}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Grid:
        """The grid of ``to_dict()``'s output."""
        return cls(envs=list(data["envs"]), preset=data.get("preset"), settings=dict(data.get("settings", {})))


#: Plural flags of ``pcrl sweep`` for the settings that name a run (``--methods preco,ls``).
PLURAL_FLAGS = {"method": "--methods", "seed": "--seeds", "reward_dim": "--reward-dims"}


def add_sweep_arguments(parser: Any) -> None:
    """Adds one ``--setting LIST`` option per pcrl train setting (a comma list sweeps it), help from its docstring.

    ``--methods``, ``--seeds`` and ``--reward-dims`` are aliases of ``--method``, ``--seed`` and
    ``--reward-dim``; integer settings also take ranges (``--seeds 0-4``). Every option defaults to
    None, and ``settings_from_args`` reads back the ones given.
    """
    for name, (_, doc, _) in setting_fields().items():
        if name == "env" or name in FIXED_SETTINGS:
            continue
        flags = ["--" + name.replace("_", "-")]
        if name in PLURAL_FLAGS:
            flags.append(PLURAL_FLAGS[name])
        parser.add_argument(*flags, dest=name, metavar="LIST", default=None, help=f"{doc} (a comma list sweeps it)")


def settings_from_args(args: Any) -> dict[str, list[Any]]:
    """The settings given to ``add_sweep_arguments``'s options, each as its list of values."""
    out = {}
    for name in setting_fields():
        text = getattr(args, name, None)
        if name != "env" and name not in FIXED_SETTINGS and text is not None:
            out[name] = parse_values(name, text)
    return out


#: Keys a sweep TOML file may have at its top level (besides the [settings] table).
TOML_KEYS = ("env", "envs", "preset", "methods", "seeds", "reward_dims", "settings", "out", "workers", "retries", "ray")


def read_toml(path: str | os.PathLike) -> tuple[Grid | None, dict[str, Any]]:
    """A sweep file: its grid (None when it names no env) and its engine options (out, workers, retries, ray).

    The file::

        env = "fruit-tree"            # or envs = ["fruit-tree", "mo-reacher"]
        preset = "quick"
        methods = ["preco", "ls"]     # as the flags: also seeds = "0-4", reward_dims = [3, 5]
        out = "sweeps/quick"          # optional: workers = 2, retries = 2, ray = "local"

        [settings]                    # any pcrl train setting; a list sweeps it
        num_preference_samples = 200
        entropy_coef = [0.1, 0.3]
    """
    try:
        import tomllib
    except ImportError:  # Python 3.10: the same parser as the tomli package
        try:
            import tomli as tomllib
        except ImportError:
            raise ValueError("file: reading a sweep file needs Python 3.11 (tomllib) or the tomli package") from None
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"file: {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"file: {str(path)!r} is not valid TOML ({error})") from None
    unknown = sorted(set(data) - set(TOML_KEYS))
    if unknown:
        raise ValueError(
            f"file: {str(path)!r} has unknown key(s) {unknown}; expected keys among {', '.join(TOML_KEYS)}"
        )
    settings = dict(data.get("settings", {}))
    if not isinstance(settings, dict):
        raise ValueError(f"file: [settings] in {str(path)!r} must be a table, got {type(settings).__name__}")
    for key, name in (("methods", "method"), ("seeds", "seed"), ("reward_dims", "reward_dim")):
        if key in data:
            if name in settings:
                raise ValueError(f"file: {str(path)!r} gives both {key} and settings.{name}; give one")
            settings[name] = data[key]
    # Text values of integer settings may be ranges, as on the command line.
    kinds = _setting_types()
    for name, values in list(settings.items()):
        if isinstance(values, str) and kinds.get(name) == "int":
            settings[name] = parse_values(name, values)
    envs = data.get("envs", data.get("env"))
    if isinstance(envs, str):
        envs = [envs]
    options = {key: data[key] for key in ("out", "workers", "retries", "ray") if key in data}
    if envs is None:
        if settings or "preset" in data:
            raise ValueError(f'file: {str(path)!r} gives settings but no env (env = "fruit-tree")')
        return None, options
    return Grid(envs=list(envs), preset=data.get("preset"), settings=settings), options


# ---- tasks ----------------------------------------------------------------------------------------


def _value_text(value: Any) -> str:
    # A setting value as it appears in a task name (file-name safe).
    text = format(value, "g") if isinstance(value, float) else str(value)
    return re.sub(r"[^A-Za-z0-9.+-]", "_", text)


@dataclass
class Task:
    """One point of a sweep's grid: one run."""

    name: str
    """The run's name: its directory under DIR/runs and its log under DIR/logs."""
    env: str
    """The env short name."""
    settings: dict[str, Any]
    """The point's settings (one value each), over the grid's preset."""
    config: dict[str, Any] | None
    """The resolved run config (``RunConfig.to_dict()``), None when the settings are invalid."""
    error: str | None = None
    """Why the settings are invalid (the config's ValueError), None when they are valid."""

    @property
    def threads(self) -> int:
        """The CPUs the task uses: the larger of its torch and env threads."""
        if self.config is None:
            return 1
        return max(int(self.config.get("torch_threads", 1)), int(self.config.get("env_threads", 1)))

    def to_dict(self) -> dict[str, Any]:
        """The task as sweep.json stores it."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Task:
        """The task of ``to_dict()``'s output."""
        return cls(
            name=data["name"],
            env=data["env"],
            settings=dict(data["settings"]),
            config=data.get("config"),
            error=data.get("error"),
        )


def expand(grid: Grid) -> list[Task]:
    """The tasks of a grid: every env crossed with every swept setting, each with its config (or its error).

    Order: env, reward_dim, the other swept settings, seed, method (so the methods of one seed
    finish close together). Names are ``<env>-<k>d-<method>-s<seed>`` followed by
    ``-<setting>=<value>`` for every other swept setting.
    """
    axes = grid.axes
    order = [a for a in ("reward_dim",) if a in grid.settings]
    order += [a for a in grid.settings if a not in NAME_SETTINGS]
    order += [a for a in ("seed", "method") if a in grid.settings]
    tasks: list[Task] = []
    for env in grid.envs:
        profile = get_profile(env)
        for combo in itertools.product(*(grid.settings[a] for a in order)):
            settings = dict(zip(order, combo))
            k = settings.get("reward_dim") or profile.default_reward_dim
            method = settings.get("method", "preco")
            seed = settings.get("seed", 0)
            name = f"{env}-{k}d-{method}-s{seed}"
            name += "".join(f"-{a}={_value_text(settings[a])}" for a in order if a in axes and a not in NAME_SETTINGS)
            try:
                config = build_config(env, grid.preset, {**settings, **FIXED_SETTINGS}).to_dict()
                error = None
            except ValueError as exc:
                config, error = None, f"ValueError: {exc}"
            tasks.append(Task(name=name, env=env, settings=settings, config=config, error=error))
    names = [t.name for t in tasks]
    if len(set(names)) != len(names):
        raise ValueError(f"grid: two points share a run name ({sorted(n for n in names if names.count(n) > 1)[0]})")
    return tasks


# ---- the sweep directory --------------------------------------------------------------------------


def read_sweep(sweep_dir: str | os.PathLike) -> tuple[Grid, list[Task]]:
    """The grid and the tasks of a sweep directory (its sweep.json)."""
    sweep_dir = Path(sweep_dir)
    path = sweep_dir / SWEEP_FILE
    if not path.exists():
        raise FileNotFoundError(f"sweep_dir: {str(sweep_dir)!r} is not a pcrl sweep directory (no {SWEEP_FILE})")
    data = pio.read_json(path)
    if not isinstance(data, dict) or data.get("version") != SWEEP_VERSION:
        version = data.get("version") if isinstance(data, dict) else None
        raise pio.RunFileError(f"{path}: expected a sweep file of version {SWEEP_VERSION}, got {version!r}")
    return Grid.from_dict(data["grid"]), [Task.from_dict(t) for t in data["tasks"]]


def read_status(sweep_dir: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Each task's state as status.json last recorded it ({} before the first start)."""
    path = Path(sweep_dir) / STATUS_FILE
    return pio.read_json(path)["tasks"] if path.exists() else {}


def run_dir_of(sweep_dir: str | os.PathLike, name: str) -> Path:
    """The run directory of task ``name``."""
    return Path(sweep_dir) / RUNS_DIR / name


def log_path_of(sweep_dir: str | os.PathLike, name: str) -> Path:
    """The log file of task ``name``."""
    return Path(sweep_dir) / LOGS_DIR / f"{name}.log"


__all__ = [
    "SWEEP_VERSION",
    "SWEEP_FILE",
    "STATUS_FILE",
    "RUNS_DIR",
    "LOGS_DIR",
    "REPORT_DIR",
    "NAME_SETTINGS",
    "FIXED_SETTINGS",
    "parse_values",
    "Grid",
    "PLURAL_FLAGS",
    "add_sweep_arguments",
    "settings_from_args",
    "TOML_KEYS",
    "read_toml",
    "Task",
    "expand",
    "read_sweep",
    "read_status",
    "run_dir_of",
    "log_path_of",
]
