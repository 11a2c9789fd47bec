"""Scenario files: validation, the paper's layouts, and the scene meshes built from them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from afford_jax.scene import (
    SCENARIO_NAMES,
    available_scenarios,
    build_scene_mesh,
    load_scenario,
    parse_scenario,
    scenario_path,
    scene_parts,
)

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def scenarios():
    return {n: load_scenario(n) for n in SCENARIO_NAMES}


def test_all_scenarios_load_by_name_and_path(scenarios):
    assert set(SCENARIO_NAMES) <= set(available_scenarios())
    for name, sc in scenarios.items():
        assert sc.name == name
        assert tuple(sc.distances) == (2.0, 4.0, 6.0)
        assert sc.heading_deg == 0.0
        assert load_scenario(REPO / "scenarios" / f"{name}.yaml") == sc


def test_one_source_of_scenario_files():
    # The package folder is the source (shipped as package data); the repository's top-level
    # scenarios/ is a link to it, so the two cannot drift apart.
    pkg = REPO / "afford_jax" / "scenarios"
    assert (REPO / "scenarios").is_dir()
    assert (REPO / "scenarios").resolve() == pkg.resolve()
    assert set(available_scenarios()) == {p.stem for p in pkg.glob("*.yaml")}
    assert scenario_path("scenario_1a").parent.resolve() == pkg.resolve()


def test_layouts_follow_the_paper(scenarios):
    for name, sc in scenarios.items():
        tops = sc.ground_truth_tops()
        assert tops, name
        for t in tops:
            out_of_reach = t["near_edge"] >= 1.0 or t["height"] >= 1.45
            if name == "scenario_1b":
                assert out_of_reach, (name, t["name"])
            else:
                assert 0.30 <= t["near_edge"] <= 0.45 and 0.70 <= t["height"] <= 0.85, (
                    name,
                    t["name"],
                )
                along = t["center"][0] - sc.start[0]
                assert 0.5 < along < 6.0, (name, t["name"])
    sides = {
        n: {np.sign(t["lateral"]) for t in sc.ground_truth_tops()} for n, sc in scenarios.items()
    }
    assert sides["scenario_1a"] == {1.0} and sides["scenario_2"] == {1.0}
    assert sides["scenario_3"] == {1.0, -1.0} and sides["scenario_4"] == {1.0, -1.0}
    # Scenario 2: two adjacent tables, a gap of a few cm between them along the path.
    a, b = sorted(scenarios["scenario_2"].tables, key=lambda t: t.center[0])
    gap = (b.center[0] - b.size[0] / 2) - (a.center[0] + a.size[0] / 2)
    assert 0.02 < gap <= 0.12
    # Scenario 3 overlaps left and right along the path (simultaneous); scenario 4 does not (alternating).
    l3, r3 = scenarios["scenario_3"].tables
    assert abs(l3.center[0] - r3.center[0]) < 0.5 * l3.size[0]


def _write(tmp_path, data, name="s.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def _base():
    return yaml.safe_load((REPO / "scenarios" / "scenario_1a.yaml").read_text())


def test_missing_field_names_field_and_file(tmp_path):
    d = _base()
    del d["hallway"]["width"]
    p = _write(tmp_path, d, "missing.yaml")
    with pytest.raises(ValueError, match=r"missing\.yaml.*hallway\.width"):
        load_scenario(p)


def test_negative_size_names_field_and_file(tmp_path):
    d = _base()
    d["tables"][0]["size"] = [1.8, -0.7]
    p = _write(tmp_path, d, "negative.yaml")
    with pytest.raises(ValueError, match=r"negative\.yaml.*tables\.0\.size\.1"):
        load_scenario(p)


def test_unknown_key_names_field_and_file(tmp_path):
    d = _base()
    d["tables"][0]["colour"] = "red"
    p = _write(tmp_path, d, "unknown.yaml")
    with pytest.raises(ValueError, match=r"unknown\.yaml.*tables\.0\.colour"):
        load_scenario(p)


def test_a_changed_file_is_parsed_again(tmp_path):
    d = _base()
    p = _write(tmp_path, d)
    first = load_scenario(p)
    assert load_scenario(p) == first
    d["tables"][0]["height"] = first.tables[0].height + 0.1  # same file, new text
    _write(tmp_path, d)
    again = load_scenario(p)
    assert again.tables[0].height == pytest.approx(first.tables[0].height + 0.1)


def test_unknown_name_lists_available():
    with pytest.raises(ValueError, match="scenario_1a"):
        load_scenario("scenario_99")


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_scenario(tmp_path / "nope.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("name: [unclosed\n")
    with pytest.raises(ValueError, match="bad.yaml"):
        load_scenario(p)
    p.write_text("- a list\n")
    with pytest.raises(ValueError, match="mapping"):
        load_scenario(p)


def test_table_top_height_against_trimesh_rays(scenarios):
    # trimesh's ray casting is the reference: a ray from above the centre of each top lands on it.
    for sc in scenarios.values():
        mesh = build_scene_mesh(sc)
        tops = sc.ground_truth_tops()
        origins = np.array([[t["center"][0], t["center"][1], 3.0] for t in tops])
        locs, idx, _ = mesh.ray.intersects_location(
            origins, np.tile([0.0, 0.0, -1.0], (len(tops), 1))
        )
        for k, t in enumerate(tops):
            z = locs[idx == k][:, 2].max()
            assert abs(z - t["z"]) < 1e-6  # exact geometry, float rounding only


def test_mesh_parts_volumes_match_their_boxes(scenarios):
    parts = scene_parts(scenarios["scenario_1a"])
    assert {"floor", "wall_left", "wall_right", "table:left_table"} <= set(parts)
    t = scenarios["scenario_1a"].tables[0]
    under = t.height - t.top_thickness
    expect = (
        t.size[0] * t.size[1] * t.top_thickness
        + 4 * t.leg_size**2 * under
        + t.size[0] * 0.02 * t.apron_height  # apron panel is 2 cm thick
    )
    # Parts are disjoint boxes except the legs touching the apron's edge: volumes add up.
    assert abs(parts["table:left_table"].volume - expect) < 1e-9


def test_ramps_and_boxes_any_heading_and_floor(tmp_path):
    d = _base()
    d.update(
        floor_z=0.4,
        heading_deg=37.0,
        ramps=[
            {
                "center": [3.0, -0.5, 0.9],
                "size": [2.0, 1.0, 0.1],
                "slope_deg": 30.0,
                "yaw_deg": 37.0,
            }
        ],
        boxes=[{"center": [6.0, 0.5, 0.65], "size": [0.4, 0.4, 0.5]}],
    )
    sc = parse_scenario(d)
    np.testing.assert_allclose(
        sc.direction, [np.cos(np.radians(37)), np.sin(np.radians(37)), 0], atol=1e-12
    )
    parts = scene_parts(sc)
    ramp = parts["ramp:0"]
    # The ramp's up-facing side has the analytic normal of a 30 deg slope rising along its yaw.
    a, s = np.radians(37.0), np.radians(30.0)
    n_expect = np.array([-np.sin(s) * np.cos(a), -np.sin(s) * np.sin(a), np.cos(s)])
    up = ramp.face_normals[ramp.face_normals[:, 2] > 0.5]
    np.testing.assert_allclose(up.mean(0), n_expect, atol=1e-9)
    # Its top surface passes through the given centre.
    top = trimesh.proximity.closest_point(ramp, [[3.0, -0.5, 0.9]])[1][0]
    assert top < 1e-9
    assert parts["floor"].bounds[1][2] == pytest.approx(0.4)
    with pytest.raises(ValueError, match="ramps.0.slope_deg"):
        parse_scenario({**d, "ramps": [{**d["ramps"][0], "slope_deg": 95.0}]})


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.update(distances=[]), "distances"),
        (lambda d: d.update(distances=[float("inf")]), "distances.0"),
        (lambda d: d.update(heading_deg=float("inf")), "heading_deg"),
        (lambda d: d.update(heading_deg=float("nan")), "heading_deg"),
        (lambda d: d.update(start=[float("nan"), 0.0]), "start.0"),
        (lambda d: d["tables"][0].update(height=float("inf")), "tables.0.height"),
        (lambda d: d["hallway"].update(length=1e6), "hallway.length"),
        (lambda d: d["sensor"].update(width=100_000), "sensor"),
    ],
)
def test_non_finite_and_oversized_fields_name_the_field(tmp_path, edit, field):
    data = load_scenario("scenario_2").model_dump(mode="json")
    edit(data)
    p = tmp_path / "edited.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=rf"edited\.yaml.*field '{field}'"):
        load_scenario(p)


def test_scene_size_is_limited_before_parsing(tmp_path):
    from afford_jax.scene._scenario import MAX_SCENARIO_BYTES, MAX_SCENE_OBJECTS

    data = load_scenario("scenario_2").model_dump(mode="json")
    table = data["tables"][0]
    data["tables"] = [dict(table, name=f"t{i}") for i in range(MAX_SCENE_OBJECTS + 1)]
    with pytest.raises(ValueError, match=f"at most {MAX_SCENE_OBJECTS}"):
        parse_scenario(data, "many")
    p = tmp_path / "huge.yaml"
    p.write_text("# padding\n" * (MAX_SCENARIO_BYTES // 10 + 1) + yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"huge\.yaml.*bytes; at most"):
        load_scenario(p)
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(ValueError, match="is a folder"):
        load_scenario(tmp_path / "dir.yaml")
