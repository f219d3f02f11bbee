"""Profiles: named partial params files (``profiles/NAME.yaml``) run as DVC experiments.

A profile has the shape of ``params.yaml`` and holds only the keys it changes, each with a
comment saying why. Resolving it deep-merges it over ``params.yaml`` and validates the
result with :mod:`taec.params`, so a typo in a profile stops with the same one-line error,
naming the key. Mappings merge key by key; any other value (a list included) replaces the
one in ``params.yaml``; a key written ``~name`` (with no value) deletes ``name``, as DVC's
``-S '~key'`` does::

    methods:
      names: [taec, sac_constant]
      overrides:          # an entry per method in names: the other three go
        ~flat_taec:
        ~sac:
        ~ppo:

``dvc exp run -S`` takes the same changes as flags (:func:`flags`): ``-S key=value`` per
leaf, lists as JSON without spaces, null as ``null``, ``-S '~key'`` per deletion and
``+key=value`` for a key that ``params.yaml`` lacks.

    python -m taec.profiles list             # the profiles in profiles/
    python -m taec.profiles show quick       # the resolved params, YAML
    python -m taec.profiles check quick      # validate only
    python -m taec.profiles flags quick      # the -S flags of `dvc exp run`, shell-quoted
    python -m taec.profiles run quick        # dvc exp run -n quick <flags> (make repro)
    python -m taec.profiles restore          # params.yaml back after a profile run

``run`` and ``restore`` keep the workspace consistent across profiles (:func:`run_profile`):
``dvc exp run`` leaves the experiment's ``params.yaml``, ``dvc.lock`` and outputs in the
workspace, and refuses a name that the commit's experiments already have. Paths come from
arguments (defaults relative to the current directory); nothing here reads the environment.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import re
import shlex
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

# The params loader's private helpers: a profile is validated exactly as params.yaml is.
from taec.params import (
    ParamsError,
    _missing_keys,
    _UniqueKeyLoader,
    load_params,
    validate_mapping,
)

__all__ = [
    "ProfileError",
    "profile_names",
    "profile_path",
    "load_profile",
    "merge",
    "resolve_profile",
    "hydra_value",
    "flags",
    "run_profile",
    "restore_base",
    "main",
]

DELETE = "~"
"""A profile key starting with this deletes the key of that name (DVC's ``-S '~key'``)."""

STATE = Path(".dvc/tmp/taec-profile.json")
"""Where :func:`run_profile` records which profile the workspace holds (DVC's tmp dir,
ignored by git); relative to the repository root."""


class ProfileError(ParamsError):
    """A profile that cannot be read, merged or run: one line, naming the file and key."""


def profile_names(profiles_dir: Path = Path("profiles")) -> list[str]:
    """The profiles in ``profiles_dir``: the stems of its ``*.yaml`` files, sorted."""
    return sorted(p.stem for p in profiles_dir.glob("*.yaml"))


def profile_path(profile: str | Path, profiles_dir: Path = Path("profiles")) -> Path:
    """The file of ``profile``: a name in ``profiles_dir`` (``quick``) or a path to a
    ``.yaml`` file. An unknown name raises :class:`ProfileError` listing the profiles."""
    text = str(profile)
    if text.endswith((".yaml", ".yml")) or "/" in text:
        path = Path(profile)
        if not path.is_file():
            raise ProfileError(f"{path}: no such profile file")
        return path
    path = profiles_dir / f"{text}.yaml"
    if not path.is_file():
        found = ", ".join(profile_names(profiles_dir)) or "none"
        raise ProfileError(f"unknown profile {text!r}; profiles in {profiles_dir}/: {found}")
    return path


def _read_yaml(path: Path) -> Any:
    try:
        return yaml.load(path.read_text(), Loader=_UniqueKeyLoader)  # a SafeLoader
    except OSError as e:
        raise ProfileError(f"{path}: cannot be read ({e.strerror})") from e
    except ValueError as e:  # a key written twice (taec.params._DuplicateKey)
        raise ProfileError(f"{path}: {e}") from e
    except yaml.YAMLError as e:
        first = str(e).splitlines()[0] if str(e) else "invalid YAML"
        raise ProfileError(f"{path}: not valid YAML ({first})") from e


def load_profile(path: Path) -> dict[str, Any]:
    """The nested partial params mapping in ``path`` (a key written twice is refused)."""
    raw = _read_yaml(path)
    if not isinstance(raw, dict) or not raw:
        raise ProfileError(f"{path}: a profile is a non-empty mapping in the shape of params.yaml")
    return raw


def merge(
    base: Mapping[str, Any], profile: Mapping[str, Any], source: str = "profile", prefix: str = ""
) -> dict[str, Any]:
    """``base`` with ``profile`` deep-merged over it (module docstring); neither changes.

    A ``~key`` must name a key of ``base`` and hold no value. An empty mapping may only
    add a key that ``base`` lacks (``methods.overrides.ppo: {}``): anywhere else it would
    change nothing. Both mistakes raise :class:`ProfileError` naming the dotted key.
    """
    out = copy.deepcopy(dict(base))
    for key, value in profile.items():
        dotted = f"{prefix}{key}"
        if isinstance(key, str) and key.startswith(DELETE):
            name = key[len(DELETE) :]
            if value is not None:
                raise ProfileError(f"{source}: key '{dotted}': a deletion holds no value")
            if name not in out:
                raise ProfileError(
                    f"{source}: key '{dotted}': params.yaml has no '{prefix}{name}' to delete"
                )
            del out[name]
        elif isinstance(value, Mapping):
            below = out.get(key)
            if not value and isinstance(below, Mapping):
                raise ProfileError(
                    f"{source}: key '{dotted}' is an empty mapping, which changes nothing"
                    " here: leave it out"
                )
            start = below if isinstance(below, Mapping) else {}
            out[key] = merge(start, value, source, f"{dotted}.")
        else:
            out[key] = copy.deepcopy(value)
    return out


def _validated(raw: dict[str, Any], source: str) -> dict[str, Any]:
    """``raw`` validated as :func:`taec.params.load_params` validates a file."""
    try:
        params = validate_mapping(raw, source)
    except ParamsError as e:
        raise ProfileError(str(e)) from None
    dump = params.model_dump(mode="json")
    missing = _missing_keys(dump, raw)
    if missing:
        raise ProfileError(f"{source}: missing key '{missing[0]}' (a profile deletes it)")
    return dump


def _base_raw(params: Path) -> dict[str, Any]:
    load_params(params)  # params.yaml's own problems name params.yaml
    raw = _read_yaml(params)
    assert isinstance(raw, dict)
    return raw


def resolve_profile(
    profile: str | Path, params: Path = Path("params.yaml"), profiles_dir: Path = Path("profiles")
) -> dict[str, Any]:
    """``params`` with the profile merged over it, validated: every key, as
    ``Params.model_dump(mode="json")`` gives them (a full params mapping)."""
    path = profile_path(profile, profiles_dir)
    merged = merge(_base_raw(params), load_profile(path), str(path))
    return _validated(merged, str(path))


_BARE = re.compile(r"[A-Za-z_][A-Za-z0-9_\-./]*")
_HYDRA_WORDS = {"true", "false", "null", "inf", "nan"}


def hydra_value(value: Any, key: str = "value", in_list: bool = False) -> str:
    """``value`` as a ``dvc exp run -S`` value (Hydra's override grammar, which DVC then
    writes into params.yaml): null, true / false, numbers, lists as JSON without spaces,
    strings bare where Hydra reads them back as the same string, else double-quoted.

    A float whose shortest form has an exponent but no point (1e-06) is refused: DVC
    writes it back as ``1e-06``, which YAML 1.1 readers (PyYAML, so taec.params) read as
    a string.
    """
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
        text = repr(value)
        if "e" in text and "." not in text.split("e")[0]:
            raise ProfileError(
                f"key '{key}': {text} would reach params.yaml as the string '{text}'"
                " (DVC writes it so, YAML 1.1 reads it so); write it in params.yaml instead"
            )
        return text
    if isinstance(value, str):
        if '"' in value or "\\" in value:
            raise ProfileError(f"key '{key}': a -S string cannot hold quotes or backslashes")
        bare = _BARE.fullmatch(value) and value.lower() not in _HYDRA_WORDS
        return value if bare and not in_list else f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ",".join(hydra_value(v, key, in_list=True) for v in value) + "]"
    if isinstance(value, Mapping) and not value:
        return "{}"
    raise ProfileError(f"key '{key}': no -S form for {type(value).__name__} {value!r}")


def _flags(profile: Mapping[str, Any], base: Mapping[str, Any] | None, prefix: str) -> list[str]:
    out: list[str] = []
    for key, value in profile.items():
        if isinstance(key, str) and key.startswith(DELETE):
            out += ["-S", f"{DELETE}{prefix}{key[len(DELETE) :]}"]
            continue
        dotted = f"{prefix}{key}"
        present = base is not None and key in base
        below = base.get(key) if base is not None else None
        if isinstance(value, Mapping) and value:
            out += _flags(value, below if isinstance(below, Mapping) else None, f"{dotted}.")
        else:
            out += ["-S", f"{'' if present else '+'}{dotted}={hydra_value(value, dotted)}"]
    return out


def flags(
    profile: str | Path, params: Path = Path("params.yaml"), profiles_dir: Path = Path("profiles")
) -> list[str]:
    """The arguments of ``dvc exp run`` that turn ``params`` into the profile:
    ``["-S", "train.iterations=1000", "-S", "train.seeds=[0]", ...]``, in the profile's
    order. The profile is resolved (validated) first, so a bad one gives no flags."""
    resolve_profile(profile, params, profiles_dir)
    return _flags(load_profile(profile_path(profile, profiles_dir)), _base_raw(params), "")


# --- Running a profile as a DVC experiment --------------------------------------------


def _dvc(dvc: str, *args: str, cwd: Path, quiet: bool = False) -> int:
    """Run ``dvc args`` in ``cwd``; its exit code. An interrupt waits for dvc to stop."""
    kw: dict[str, Any] = {"capture_output": True, "text": True} if quiet else {}
    if quiet:
        return subprocess.run([dvc, *args], cwd=cwd, check=False, **kw).returncode
    proc = subprocess.Popen([dvc, *args], cwd=cwd)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        proc.wait()  # dvc got the same SIGINT: let it unlock and write dvc.lock
        raise


def _read(path: Path) -> str | None:
    return path.read_text() if path.is_file() else None


def _write(path: Path, text: str | None) -> None:
    if text is None:
        path.unlink(missing_ok=True)
    else:
        path.write_text(text)


def _load_state(state: Path) -> dict[str, Any]:
    if not state.is_file():
        return {"active": None, "base": None, "profiles": {}}
    doc: dict[str, Any] = json.loads(state.read_text())
    return doc


def _save_state(state: Path, doc: dict[str, Any]) -> None:
    state.parent.mkdir(parents=True, exist_ok=True)
    tmp = state.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(state)


def _consistent(dvc: str, root: Path) -> bool:
    """Whether the workspace matches its dvc.lock (``dvc status``): then every output is
    in the cache, and ``dvc checkout`` to another lock loses nothing."""
    return _dvc(dvc, "status", "-q", cwd=root, quiet=True) == 0


def _checkout(dvc: str, root: Path, what: str) -> None:
    print(f"dvc checkout: the outputs of {what} from the cache", flush=True)
    if _dvc(dvc, "checkout", "--allow-missing", cwd=root) != 0:
        print("  (some were not in the cache: their stages will run)", flush=True)


def _leave_profile(doc: dict[str, Any], params: Path, state: Path, dvc: str) -> None:
    """Put the base params.yaml and dvc.lock back, keeping the active profile's lock."""
    root, lock = params.parent, params.parent / "dvc.lock"
    name, base = doc["active"], doc["base"]
    current = yaml.safe_load(params.read_text())
    if current not in (doc["applied"], yaml.safe_load(base["params.yaml"])):
        raise ProfileError(
            f"{params} was edited since the {name!r} profile ran, so it is neither that"
            f" profile's nor the one saved before it; to keep it as it is, delete {state}"
        )
    consistent = _consistent(dvc, root)
    doc["profiles"][name] = {"dvc.lock": _read(lock)}
    _write(params, base["params.yaml"])
    _write(lock, base["dvc.lock"])
    doc["active"] = None
    print(f"{params}, dvc.lock: back from the {name!r} profile to the saved ones", flush=True)
    if consistent:
        _checkout(dvc, root, params.name)
    else:
        print(
            f"  (the {name!r} run did not finish: its outputs stay; dvc repro reruns what differs)",
            flush=True,
        )


def restore_base(params: Path = Path("params.yaml"), state: Path = STATE, dvc: str = "dvc") -> bool:
    """After a profile run (:func:`run_profile`), put back the ``params.yaml`` and
    ``dvc.lock`` saved before it, and their outputs from the cache, so that ``dvc repro``
    runs on params.yaml again. True if there was a profile to leave.

    Refuses (:class:`ProfileError`) when params.yaml was edited since the profile ran.
    The outputs are checked out only if the workspace matches the profile's dvc.lock (the
    run finished): an unfinished stage's partial outputs are never in the cache.
    """
    doc = _load_state(state)
    if doc.get("active") is None:
        return False
    _leave_profile(doc, params, state, dvc)
    _save_state(state, doc)
    return True


def _experiments(dvc: str, root: Path) -> list[str]:
    """The names of the experiments on the current commit (``dvc exp list``)."""
    out = subprocess.run(
        [dvc, "exp", "list", "--name-only"],
        cwd=root,
        capture_output=True,
        text=True,
        check=False,
    )
    return out.stdout.split()


def run_profile(
    profile: str,
    params: Path = Path("params.yaml"),
    profiles_dir: Path = Path("profiles"),
    state: Path = STATE,
    dvc: str = "dvc",
) -> int:
    """``dvc exp run -n PROFILE <flags>`` in the workspace; dvc's exit code.

    What ``dvc exp run`` does, and how this handles it:

    - It leaves the experiment's params.yaml, dvc.lock and outputs in the workspace. So
      the params.yaml and dvc.lock from before are saved in ``state`` first, and
      :func:`restore_base` (``make repro`` without a profile) puts them back.
    - It refuses a name that an experiment of the current commit has ("Experiment
      conflicts with existing experiment"), and its ``-f`` would rerun every stage. So an
      experiment of that name on this commit is removed (``dvc exp remove``) first; its
      outputs stay in the cache.
    - The stages write persistent outputs, which DVC's run cache skips: only a dvc.lock
      that matches the outputs makes a stage up to date. So a profile run again after
      another one gets its own dvc.lock back, and its outputs by ``dvc checkout``, and
      reruns only what changed or had not finished.
    """
    tokens = flags(profile, params, profiles_dir)
    name = profile_path(profile, profiles_dir).stem
    root, lock = params.parent, params.parent / "dvc.lock"
    doc = _load_state(state)
    if doc.get("active") not in (None, name):
        _leave_profile(doc, params, state, dvc)
    if doc.get("active") is None:
        doc["base"] = {"params.yaml": params.read_text(), "dvc.lock": _read(lock)}
        saved = doc["profiles"].get(name, {}).get("dvc.lock")
        if saved is not None:
            consistent = _consistent(dvc, root)
            _write(lock, saved)
            print(f"dvc.lock: the {name!r} profile's, from its last run", flush=True)
            if consistent:
                _checkout(dvc, root, f"the {name!r} profile's last run")
    doc["active"] = name
    doc["applied"] = merge(
        yaml.safe_load(doc["base"]["params.yaml"]),
        load_profile(profile_path(profile, profiles_dir)),
    )
    _save_state(state, doc)
    if name in _experiments(dvc, root):
        print(
            f"dvc exp remove {name}: this commit's experiment of that name is replaced by"
            " this run (its outputs stay in the cache)",
            flush=True,
        )
        _dvc(dvc, "exp", "remove", name, cwd=root)
    print(shlex.join(["dvc", "exp", "run", "-n", name, *tokens]), flush=True)
    rc = _dvc(dvc, "exp", "run", "-n", name, *tokens, cwd=root)
    print(
        f"\n{params} and dvc.lock now hold the {name!r} profile; `make repro` (or"
        f" `python -m taec.profiles restore`) puts {params.name}'s back",
        flush=True,
    )
    return rc


# --- CLI ---------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m taec.profiles {list,show,check,flags,run,restore} [NAME]`` (module
    docstring); exit 2 with one line on a bad profile."""
    ap = argparse.ArgumentParser(
        prog="python -m taec.profiles", description=__doc__.splitlines()[0]
    )
    ap.add_argument("command", choices=["list", "show", "check", "flags", "run", "restore"])
    ap.add_argument("profile", nargs="?", help="a profile of --profiles-dir, or a .yaml path")
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--profiles-dir", type=Path, default=Path("profiles"))
    ap.add_argument("--state", type=Path, default=None, help=f"default: {STATE} beside --params")
    ap.add_argument("--dvc", default="dvc", help="the dvc executable")
    a = ap.parse_args(argv)
    state = a.state if a.state is not None else a.params.parent / STATE
    needs_profile = a.command not in ("list", "restore")
    if needs_profile and a.profile is None:
        found = ", ".join(profile_names(a.profiles_dir)) or "none"
        print(
            f"error: {a.command} needs a profile; profiles in {a.profiles_dir}/: {found}",
            file=sys.stderr,
        )
        return 2
    try:
        if a.command == "list":
            print("\n".join(profile_names(a.profiles_dir)))
        elif a.command == "show":
            resolved = resolve_profile(a.profile, a.params, a.profiles_dir)
            print(yaml.safe_dump(resolved, sort_keys=False), end="")
        elif a.command == "check":
            resolve_profile(a.profile, a.params, a.profiles_dir)
            print(f"{profile_path(a.profile, a.profiles_dir)} on {a.params}: ok")
        elif a.command == "flags":
            print(shlex.join(flags(a.profile, a.params, a.profiles_dir)))
        elif a.command == "run":
            return run_profile(a.profile, a.params, a.profiles_dir, state, a.dvc)
        else:
            restore_base(a.params, state, a.dvc)
    except ParamsError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
