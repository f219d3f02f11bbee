"""Malformed variants of params.yaml, generated from the file and the schema (issue 17).

Every leaf of params.yaml gets a value of the wrong type; every number a non-finite value
(floats) and, where the schema bounds it, a value beyond the bound; every section an
unknown key and a key written twice; every key and every section is removed (a params
file spells out every key); and the file as a
whole is replaced by invalid YAML and by binary bytes. Each variant must raise
ParamsError with one line that names the key (``load_params``, in process). A sample of
them also goes through ``python -m taec.params``, which must exit 2 with one line on
stderr and no traceback. New fields are covered without anyone writing a case.

``TAEC_PARAMS_FUZZ=deep`` sends every variant through the command line (minutes).
"""

from __future__ import annotations

import copy
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import annotated_types
import pytest
import yaml
from pydantic import BaseModel

from taec.params import Params, ParamsError, load_params
from tests.helpers import REPO

BASE: dict[str, Any] = yaml.safe_load((REPO / "params.yaml").read_text())
DEEP = os.environ.get("TAEC_PARAMS_FUZZ") == "deep"


def _leaves(node: Any, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Any]]:
    """``(path, value)`` of every non-mapping value (and empty mapping) of ``node``."""
    if isinstance(node, dict) and node:
        for k, v in node.items():
            yield from _leaves(v, (*path, str(k)))
    else:
        yield path, node


def _field(path: tuple[str, ...]) -> Any:
    """The pydantic FieldInfo of ``path``, or None where the schema holds a free mapping."""
    model: Any = Params
    info = None
    for part in path:
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None
        info = model.model_fields.get(part)
        if info is None:
            return None
        model = info.annotation
    return info


def _set(data: dict[str, Any], path: tuple[str, ...], value: Any) -> dict[str, Any]:
    out = copy.deepcopy(data)
    node = out
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    return out


def _wrong_type(value: Any) -> Any:
    if isinstance(value, bool) or isinstance(value, int | float) or value is None:
        return "not-a-number"
    if isinstance(value, str):
        return [1, 2]  # not 12345: a field like `float | Literal["auto"]` takes a number
    return "not-a-collection"  # lists and mappings


def _beyond_bound(info: Any) -> Any:
    """A number just outside ``info``'s first numeric bound, or None if it has none."""
    for m in info.metadata:
        for attr, step in (("ge", -1), ("gt", 0), ("le", 1), ("lt", 0)):
            bound = getattr(m, attr, None) if isinstance(m, annotated_types.BaseMetadata) else None
            if isinstance(bound, int | float) and not isinstance(bound, bool):
                is_int = info.annotation is int
                if step == 0:  # gt / lt: the bound itself is outside
                    return bound
                return bound + step if is_int else bound + step * max(abs(bound), 1.0)
    return None


def variants() -> list[tuple[str, str, str]]:
    """``(id, yaml text, the key the error must name)`` of every malformed variant."""
    out: list[tuple[str, str, str]] = []

    def add(name: str, data: dict[str, Any], key: str) -> None:
        out.append((name, yaml.safe_dump(data, sort_keys=False), key))

    for path, value in _leaves(BASE):
        key = ".".join(path)
        info = _field(path)
        if info is None:
            continue  # inside a free mapping (methods.overrides.<method>)
        add(f"type:{key}", _set(BASE, path, _wrong_type(value)), key)
        takes_float = info.annotation is float or float in getattr(info.annotation, "__args__", ())
        if takes_float:
            add(f"inf:{key}", _set(BASE, path, math.inf), key)
            add(f"nan:{key}", _set(BASE, path, math.nan), key)
        if isinstance(value, int | float) and not isinstance(value, bool):
            beyond = _beyond_bound(info)
            if beyond is not None:
                add(f"range:{key}", _set(BASE, path, beyond), key)
    for section, body in BASE.items():
        if isinstance(body, dict):
            add(f"unknown:{section}", _set(BASE, (section, "bogus_key"), 1), f"{section}.bogus_key")
    for path, _ in _leaves(BASE):  # every key, required or not (issue 17, item 5)
        if _field(path) is None:
            continue  # inside a free mapping: its keys are the user's
        data = copy.deepcopy(BASE)
        node = data
        for part in path[:-1]:
            node = node[part]
        del node[path[-1]]
        add(f"missing:{'.'.join(path)}", data, ".".join(path))
    for name in Params.model_fields:  # and every whole section
        data = copy.deepcopy(BASE)
        del data[name]
        add(f"missing:{name}", data, name)
    text = (REPO / "params.yaml").read_text()
    for section in [s for s in BASE if isinstance(BASE[s], dict)]:
        # the section's first key written twice, right below itself
        lines = text.splitlines()
        i = next(j for j, ln in enumerate(lines) if ln.startswith(f"{section}:"))
        k = next(
            j for j in range(i + 1, len(lines)) if lines[j].startswith("  ") and ":" in lines[j]
        )
        dup = [*lines[: k + 1], lines[k], *lines[k + 1 :]]
        first_key = lines[k].split(":")[0].strip()
        out.append((f"duplicate:{section}", "\n".join(dup) + "\n", first_key))
    out.append(("duplicate:top", text + f"seed: {BASE['seed']}\n", "seed"))
    out.append(("yaml:unclosed", "lattice: [unclosed\n", "not valid YAML"))
    return out


VARIANTS = variants()


def _check_line(msg: str, key: str) -> None:
    assert "\n" not in msg, msg
    assert key in msg, f"{key!r} not named in: {msg}"


@pytest.mark.parametrize("name, text, key", VARIANTS, ids=[v[0] for v in VARIANTS])
def test_each_variant_is_refused_in_one_line_naming_its_key(
    tmp_path: Path, name: str, text: str, key: str
) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(text)
    with pytest.raises(ParamsError) as e:
        load_params(path)
    _check_line(str(e.value), key)


def test_the_fuzzer_covers_the_schema() -> None:
    kinds = {v[0].split(":")[0] for v in VARIANTS}
    assert kinds == {"type", "inf", "nan", "range", "unknown", "missing", "duplicate", "yaml"}
    assert sum(v[0].startswith("type:") for v in VARIANTS) >= 100  # every leaf of the file
    assert sum(v[0].startswith("missing:") for v in VARIANTS) >= 100


def _cli(path: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-m", "taec.params", str(path)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_the_command_line_exits_2_with_one_line(tmp_path: Path) -> None:
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(bytes(range(256)) * 8)
    cases = [(binary, "not a text file")]
    chosen = VARIANTS if DEEP else VARIANTS[:: max(len(VARIANTS) // 6, 1)]
    for i, (_, text, key) in enumerate(chosen):
        p = tmp_path / f"v{i}.yaml"
        p.write_text(text)
        cases.append((p, key))
    for path, key in cases:
        proc = _cli(path)
        assert proc.returncode == 2, (path, proc.stdout, proc.stderr)
        assert "Traceback" not in proc.stderr
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1, proc.stderr
        _check_line(lines[0], key)
