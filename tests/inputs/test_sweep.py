"""Case ids across upgrades (`inputs.sweep.hash_view`): a field added at a default that reproduces the old
behaviour leaves every case id — and so every finished run — valid; a change that alters results
(`MODEL_VERSION`) changes them all; a trajectory written by the previous release reads as done."""
from __future__ import annotations

import shutil
import typing
from pathlib import Path

import pytest
from pydantic import BaseModel

from segdrop.inputs import sweep as sweep_module
from segdrop.inputs.schema import Case, Numerics
from segdrop.inputs.sweep import HASH_NEUTRAL_DEFAULTS, HASH_WALLS_ONLY, ID_BASELINE, ResolvedCase, expand, load_sweep

RELEASE = Path(__file__).resolve().parents[1] / "data" / "release-0.2.0"


def _model_of(annotation):
    """The pydantic model inside an annotation (Optional[M], tuple[M, ...], M), and whether it is a list."""
    args = typing.get_args(annotation)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation, False
    for arg in args:
        if isinstance(arg, type) and issubclass(arg, BaseModel):
            return arg, typing.get_origin(annotation) in (tuple, list)
        inner, listed = _model_of(arg)
        if inner is not None:
            return inner, listed or typing.get_origin(annotation) in (tuple, list)
    return None, False


def schema_paths(model, prefix: str) -> dict[str, object]:
    """Every field path of a model, nested models included (``kinds[].label``), with its default."""
    out = {}
    for name, info in model.model_fields.items():
        path = f"{prefix}.{name}"
        default = info.get_default(call_default_factory=True)
        out[path] = list(default) if isinstance(default, tuple) else default  # as the resolved JSON has it
        inner, listed = _model_of(info.annotation)
        if inner is not None:
            out.update(schema_paths(inner, path + ("[]" if listed else "")))
    return out


def test_every_schema_field_is_in_the_id_baseline_or_registered_neutral():
    """Adding a field to Case, Numerics or a model inside them without deciding how it enters the case_id
    fails here: register it in HASH_NEUTRAL_DEFAULTS at the value that reproduces the behaviour before it
    (existing ids stay valid), or bump MODEL_VERSION if no such value exists."""
    fields = {**schema_paths(Case, "case"), **schema_paths(Numerics, "numerics")}
    registered = set(HASH_NEUTRAL_DEFAULTS) | set(HASH_WALLS_ONLY)
    # the fields inside a registered one exist only where it differs from its neutral value (which changes the
    # id anyway): a wall's point and normal are decided with case.walls itself
    undecided = sorted(p for p in set(fields) - ID_BASELINE - registered
                       if not any(p.startswith(f"{r}.") or p.startswith(f"{r}[].") for r in registered))
    assert not undecided, undecided
    assert not (ID_BASELINE & set(HASH_NEUTRAL_DEFAULTS))
    assert not sorted(ID_BASELINE - set(fields))  # the baseline names no field that is gone
    for path, neutral in HASH_NEUTRAL_DEFAULTS.items():
        # the schema's default is the neutral value: a config that does not name the field keeps its old id
        assert fields[path] == neutral, (path, fields[path], neutral)


def test_a_field_added_at_its_neutral_default_keeps_the_id_and_another_value_changes_it(monkeypatch):
    case = ResolvedCase(case=Case(N0=30), numerics=Numerics(t_end=1), swept=())
    before = case.case_id
    resolved = case.resolved
    # the schema grows a field (a list of walls, say) that reproduces the old behaviour when empty
    monkeypatch.setitem(HASH_NEUTRAL_DEFAULTS, "case.walls", [])
    grown = {"case": {**resolved["case"], "walls": []}, "numerics": resolved["numerics"]}
    assert sweep_module.short_hash(sweep_module.hash_view(grown)) == before
    used = {"case": {**resolved["case"], "walls": [{"point": [0, -3, 0], "normal": [0, 1, 0]}]},
            "numerics": resolved["numerics"]}
    assert sweep_module.short_hash(sweep_module.hash_view(used)) != before
    # nested and per-element paths too
    monkeypatch.setitem(HASH_NEUTRAL_DEFAULTS, "case.contact.rolling", 0.0)
    nested = {"case": {**resolved["case"], "contact": {**resolved["case"]["contact"], "rolling": 0.0}},
              "numerics": resolved["numerics"]}
    assert sweep_module.short_hash(sweep_module.hash_view(nested)) == before
    assert "rolling" in nested["case"]["contact"]  # the view is a copy


def test_the_walls_clock_re_ids_only_the_cases_whose_results_it_changes():
    """numerics.wall_every (default auto) and wall_tol: an unbounded case's id does not see them; a walled case at
    wall_every 1 (the walls before the clock) keeps the id it had without the fields; auto gives it a new one."""
    free = ResolvedCase(case=Case(N0=30), numerics=Numerics(t_end=1), swept=())
    other = ResolvedCase(case=Case(N0=30), numerics=Numerics(t_end=1, wall_every=7, wall_tol=1e-3), swept=())
    assert free.case_id == other.case_id
    vessel = {"shape": "box", "size": [3.0, 3.0, 3.0]}
    single = ResolvedCase(case=Case(N0=30, vessel=vessel), numerics=Numerics(t_end=1, wall_every=1), swept=())
    resolved = single.resolved
    for name in HASH_WALLS_ONLY:
        resolved["numerics"].pop(name.split(".")[1])
    assert single.case_id == sweep_module.short_hash(sweep_module.hash_view(resolved))  # the id before the clock
    clocked = ResolvedCase(case=Case(N0=30, vessel=vessel), numerics=Numerics(t_end=1), swept=())
    assert clocked.numerics.wall_every == "auto" and clocked.case_id != single.case_id


def test_a_model_version_bump_changes_every_id(monkeypatch):
    cases = expand(load_sweep(Path(__file__).resolve().parents[2] / "configs" / "beta_sweep.yaml"))
    before = [c.case_id for c in cases]
    monkeypatch.setattr(sweep_module, "MODEL_VERSION", 1)
    after = [c.case_id for c in cases]
    assert all(a != b for a, b in zip(before, after)) and len(set(after)) == len(after)


def test_a_trajectory_of_the_previous_release_reads_as_done(tmp_path):
    """tests/data/release-0.2.0 is the runs folder that segdrop 0.2.0 as released (commit 056420c, before
    the package was regrouped) wrote for release_case.yaml: this code finds its job done, keeps its case id
    and accepts the folder's sweep record without --force."""
    from segdrop.io.trajectory import config_hash, read_trajectory
    from segdrop.run.runner import job_states, sweep_change

    runs = tmp_path / "runs"
    shutil.copytree(RELEASE / "runs", runs)
    sweep = load_sweep(RELEASE / "release_case.yaml")
    (state,) = job_states(sweep, runs)
    assert state.status == "done", state
    ds = read_trajectory(state.path)
    assert ds.attrs["segdrop_version"] == "0.2.0" and ds.attrs["git_commit"].startswith("056420c")
    assert ds.attrs["case_id"] == state.job.case.case_id and ds.attrs["config_hash"] == config_hash(state.job.case)
    assert sweep_change(sweep, runs) is None


@pytest.mark.parametrize("edit", ["seeds: 2", "t_end: 0.2"])
def test_a_real_change_is_still_seen(tmp_path, edit):
    """The id rule does not hide a change that alters the jobs: another seed list or t_end is reported."""
    from segdrop.inputs.sweep import parse_sweep
    from segdrop.run.runner import job_states, sweep_change

    runs = tmp_path / "runs"
    shutil.copytree(RELEASE / "runs", runs)
    text = (RELEASE / "release_case.yaml").read_text()
    key = edit.split(":")[0]
    lines = [f"  {edit}" if line.strip().startswith(f"{key}:") and key == "t_end" else
             (edit if line.startswith(f"{key}:") else line) for line in text.splitlines()]
    sweep = parse_sweep("\n".join(lines) + "\n")
    assert sweep_change(sweep, runs) is not None
    if key == "t_end":
        assert [s.status for s in job_states(sweep, runs)] == ["pending"]
