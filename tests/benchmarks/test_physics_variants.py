"""The physics-variants benchmark: a real row on the CPU, and rows kept when a run is cut short."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from dexhier.benchmarks import physics_variants


def _run(monkeypatch, tmp_path: Path, *variants: str) -> dict:
    argv = ["physics_variants.py", "--device", "cpu", "--worlds", "4", "--quick", "--hold-sample", "1",
            "--tag", "test", "--out", str(tmp_path), "--variants", *variants]
    monkeypatch.setattr(sys, "argv", argv)
    physics_variants.main()
    (path,) = tmp_path.glob("physics_variants-cpu-*-test.json")
    return json.loads(path.read_text())


def test_a_coarser_hull_row_measures_speed_contacts_and_hold(monkeypatch, tmp_path):
    (row,) = _run(monkeypatch, tmp_path, "hull_32")["rows"]
    assert row["variant"] == "hull_32" and row["hull_vertices"] == 32
    assert row["env_control_steps_per_s"] > 0 and row["raw_control_steps_per_s"] > 0
    assert row["contacts_per_world"] > 0  # the grasps touch the object
    assert 0.0 <= row["hold_rate"] <= 1.0 and row["sim_faults"] == 0


def test_rows_measured_before_a_failure_are_on_disk(monkeypatch, tmp_path):
    def measure(name, args, **_):
        if name == "hull_32":
            raise RuntimeError("cut short")  # as a time limit or a lost machine would
        return {"variant": name, "env_control_steps_per_s": 1.0, "raw_control_steps_per_s": 1.0,
                "hold_rate": 1.0}

    monkeypatch.setattr(physics_variants, "measure", measure)
    with pytest.raises(RuntimeError, match="cut short"):
        _run(monkeypatch, tmp_path, "default", "grouped_candidates", "hull_32")
    (path,) = tmp_path.glob("physics_variants-cpu-*-test.json")
    rows = json.loads(path.read_text())["rows"]
    assert [r["variant"] for r in rows] == ["default", "grouped_candidates"]


def test_the_hull_variant_turns_the_round_primitives_off():
    assert physics_variants.scene_for(physics_variants.VARIANTS["default"]).round_primitives
    hulls = physics_variants.scene_for(physics_variants.VARIANTS["hull_round_objects"])
    assert hulls.round_primitives is False and hulls.objects == physics_variants.SceneConfig().objects


def test_the_elliptic_variant_reaches_the_model_options():
    import mujoco

    from dexhier.envs.scene import build_scene

    scene = physics_variants.scene_for(physics_variants.VARIANTS["elliptic_impratio_10"])
    opt = build_scene(scene).mjm.opt
    assert opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and opt.impratio == 10.0
