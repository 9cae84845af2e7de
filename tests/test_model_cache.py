"""The model cache (swarm_mj/model/model_cache.py): a hit is the XML dm_control generates, and anything that
changes the world, or the code generating it, is a different entry."""

from __future__ import annotations

import pytest

from swarm_mj.model import model_cache
from swarm_mj.model.airframe import load_airframe
from swarm_mj.scenario import load_scenario, resolve
from swarm_mj.model.world import build_world


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg" / "swarm-mj" / "models"


def _layout(name: str = "random_forest", seed: int = 0):
    return resolve(load_scenario(name), seed)


def test_a_hit_is_the_xml_dm_control_generates(cache):
    import numpy as np

    from swarm_mj.model.compile import compile_model

    layout, af = _layout(), load_airframe()
    fresh = build_world(layout, af)
    first = model_cache.world_xml(layout, af)  # a miss: generated and stored
    assert len(list(cache.glob("*.pickle"))) == 1
    again = model_cache.world_xml(layout, af)  # a hit
    assert first[0] == again[0] == fresh.to_xml_string() and again[1] == fresh.get_assets()
    a, b = model_cache.world_model(layout, af), compile_model(fresh)
    assert (a.nbody, a.ngeom, a.nu) == (b.nbody, b.ngeom, b.nu) and a.nu == 4 * layout.scenario.swarm.n_uav
    for name in ("geom_size", "geom_pos", "body_pos", "body_mass", "actuator_gear", "qpos0"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_every_input_of_the_world_and_the_code_change_the_key(cache, monkeypatch):
    af = load_airframe()
    base = model_cache.key(_layout(seed=0), af)
    assert model_cache.key(_layout(seed=0), af) == base  # deterministic
    assert model_cache.key(_layout(seed=1), af) != base  # random_forest: other columns, other start jitter
    assert model_cache.key(_layout("dense_gap"), af) != base
    import dataclasses

    heavier = dataclasses.replace(af, body_mass=af.body_mass * 1.1)
    assert model_cache.key(_layout(seed=0), heavier) != base
    monkeypatch.setattr(model_cache, "_code_digest", lambda: b"edited world.py")
    assert model_cache.key(_layout(seed=0), af) != base


def test_an_unreadable_entry_is_generated_again(cache):
    layout, af = _layout(), load_airframe()
    model_cache.world_xml(layout, af)
    (entry,) = cache.glob("*.pickle")
    entry.write_bytes(b"not a pickle")
    xml, _assets = model_cache.world_xml(layout, af)
    assert xml == build_world(layout, af).to_xml_string()
    assert model_cache.world_xml(layout, af)[0] == xml  # and stored again


def test_an_unwritable_cache_only_means_no_entry(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("in the way")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file"))  # .../file/swarm-mj cannot be made
    layout, af = _layout(), load_airframe()
    assert model_cache.world_model(layout, af).nu == 4 * layout.scenario.swarm.n_uav


def test_the_folder_keeps_the_newest_entries(cache, monkeypatch):
    monkeypatch.setattr(model_cache, "MAX_ENTRIES", 2)
    af = load_airframe()
    for seed in range(4):
        model_cache.world_xml(_layout(seed=seed), af)
    names = {p.stem for p in cache.glob("*.pickle")}
    assert names == {model_cache.key(_layout(seed=s), af) for s in (2, 3)}
