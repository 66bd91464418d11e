"""Contacts between bodies (sim.contacts): oracle cases of the tally, what evaluate reports, the radii in
trajectory files, the ``contacts`` audit command and the bodies in the plots."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.patches import Circle

from formpursuit.cli import main
from formpursuit.evaluation.evaluate import evaluate
from formpursuit.evaluation.plots import BODY_GID, trajectories_figure
from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import Config, config_dir, load_config
from formpursuit.sim.batched import Outcome, Trajectories, run_batch
from formpursuit.sim.contacts import ContactTally, audit_positions, concat_tallies

# the schedule serves the lab, which is not quite similar to its own world (docs/scaling.md)
pytestmark = pytest.mark.filterwarnings("ignore::formpursuit.settings.units.SimilarityWarning")

RUN, CAP = int(Outcome.RUNNING), int(Outcome.CAPTURE)
R = 0.105  # a Burger


@pytest.fixture(scope="module")
def lab() -> Config:
    """The lab with a short timeout: captures come at ~15 s, a few episodes stay cheap."""
    return load_config(config_dir() / "lab.yaml", overrides=["world.timeout_s=30"])


def _one(dp: list[list[float]], ap: list[float], tally: ContactTally, step: int = 1,
         outcome: int = RUN) -> None:
    tally.observe([0], np.array([dp]), np.array([ap]), [outcome], step)


# --- oracle cases of the tally ---------------------------------------------------------------------------


def test_min_separation_of_two_defenders_at_a_known_distance() -> None:
    t = ContactTally.empty(1, R, R)
    _one([[1.0, 1.0], [1.3, 1.4]], [5.0, 5.0], t, step=0)  # a 3-4-5 triangle: 0.5 m apart
    _one([[1.0, 1.0], [1.6, 1.8]], [5.0, 5.0], t, step=1)  # 1 m: the minimum stays
    assert t.min_separation[0] == pytest.approx(0.5, abs=1e-15)  # abs: rounding of 1.3 - 1.0 and 1.4 - 1.0
    assert t.min_gap[0] == pytest.approx(0.5 - 2 * R, abs=1e-15)
    assert not t.defender_contact[0] and not t.any_contact[0] and t.first_contact_step[0] == -1


def test_a_defender_contact_is_counted_at_its_first_step() -> None:
    t = ContactTally.empty(2, R, R)
    far = [[0.0, 0.0], [0.0, 0.5], [3.0, 3.0]]
    near = [[0.0, 0.0], [0.0, 0.2], [3.0, 3.0]]  # 0.2 m < 2 R = 0.21 m
    t.observe([0, 1], np.array([far, far]), np.array([[9.0, 9.0]] * 2), [RUN, RUN], 0)
    for step in (1, 2, 3):
        t.observe([0], np.array([near]), np.array([[9.0, 9.0]]), [RUN], step)
    assert t.defender_contact.tolist() == [True, False]
    assert t.first_contact_step.tolist() == [1, -1]
    assert not t.spawn_contact.any()  # not at step 0
    assert t.min_separation[0] == pytest.approx(0.2, abs=1e-15) and t.min_separation[1] == 0.5
    touching = ContactTally.empty(1, R, R)
    _one([[0.0, 0.0], [0.0, 0.21]], [9.0, 9.0], touching)  # exactly 2 R apart: touching is no overlap
    assert not touching.defender_contact[0]


def test_points_never_touch_and_one_defender_has_no_separation() -> None:
    t = ContactTally.empty(1, 0.0, 0.0, (2.0, 2.5))
    _one([[0.5, 0.5], [0.5, 0.5]], [0.5, 0.5], t, step=0)  # even coincident, at the wall's edge below
    _one([[2.0, 0.0], [-2.0, 2.5]], [2.0, -2.5], t)
    assert t.min_separation[0] == 0.0 and not t.any_contact[0] and not t.spawn_contact[0]
    alone = ContactTally.empty(1, R, R)
    _one([[0.0, 0.0]], [3.0, 0.0], alone)
    assert alone.min_separation[0] == np.inf and alone.summary(0.1)["min_separation_m"] is None


def test_a_wall_contact_is_a_centre_within_its_radius_of_a_wall() -> None:
    half = (2.0, 2.5)
    cases = {  # defender 1's position, the attacker's -> wall contact?
        "clear": ([1.85, 0.0], [0.0, 2.3], False),  # 0.15 m and 0.2 m from their walls > 0.105 m
        "defender at x": ([1.95, 0.0], [0.0, 2.3], True),
        "defender at -y": ([0.0, -2.45], [0.0, 2.3], True),
        "attacker at y": ([1.85, 0.0], [0.0, 2.45], True),
    }
    for name, (d1, a, expected) in cases.items():
        t = ContactTally.empty(1, R, R, half)
        _one([[0.0, 0.0], d1], a, t)
        assert bool(t.wall_contact[0]) is expected, name
    walls_off = ContactTally.empty(1, R, R, None)
    _one([[0.0, 0.0], [1.99, 0.0]], [0.0, 2.49], walls_off)
    assert not walls_off.wall_contact[0] and walls_off.summary(0.1)["wall_contact_episodes"] is None


def test_an_attacker_contact_before_the_capture_counts_the_capture_itself_not() -> None:
    dp = [[0.0, 0.0], [1.0, 0.0]]
    before = ContactTally.empty(1, R, R)
    _one(dp, [0.0, 0.15], before, step=4, outcome=RUN)  # 0.15 m < R_a + R_d, still running
    _one(dp, [0.0, 0.10], before, step=5, outcome=CAP)
    assert before.attacker_contact[0] and before.first_contact_step[0] == 4
    capture = ContactTally.empty(1, R, R)
    _one(dp, [0.0, 0.5], capture, step=4, outcome=RUN)
    _one(dp, [0.0, 0.15], capture, step=5, outcome=CAP)  # the capture step: no contact
    assert not capture.attacker_contact[0] and not capture.any_contact[0]
    breach = ContactTally.empty(1, R, R)
    _one(dp, [0.0, 0.15], breach, step=5, outcome=int(Outcome.BREACH))  # a breach beats the capture
    assert breach.attacker_contact[0]


def test_a_contact_at_step_0_is_an_overlapping_spawn() -> None:
    t = ContactTally.empty(1, R, R)
    _one([[0.0, 0.0], [0.0, 0.1]], [3.0, 0.0], t, step=0)
    assert t.spawn_contact[0] and t.first_contact_step[0] == 0


def test_summary_holds_the_promised_fields_and_chunks_join() -> None:
    a, b = ContactTally.empty(2, R, R, (2.0, 2.5)), ContactTally.empty(1, R, R, (2.0, 2.5))
    a.observe([0, 1], np.array([[[0.0, 0.0], [0.0, 0.3]], [[0.0, 0.0], [0.0, 0.2]]]),
              np.array([[1.0, 1.0], [1.0, 1.0]]), [RUN, RUN], 3)
    _one([[0.0, 0.0], [0.0, 0.4]], [1.0, 1.0], b)
    s = json.loads(json.dumps(concat_tallies([a, b]).summary(0.5)))
    assert s["min_separation_m"] == pytest.approx(0.2, abs=1e-15)
    assert s["min_gap_m"] == pytest.approx(0.2 - 2 * R, abs=1e-15)
    assert (s["defender_contact_episodes"], s["wall_contact_episodes"], s["attacker_contact_episodes"],
            s["spawn_contact_episodes"], s["contact_episodes"]) == (1, 0, 0, 0, 1)
    per = s["per_episode"]
    assert per["defender_contact"] == [False, True, False]
    assert per["first_contact_s"] == [None, 1.5, None]  # step 3 x dt 0.5 s
    assert per["min_separation_m"] == pytest.approx([0.3, 0.2, 0.4], abs=1e-15)
    assert set(per) == {"min_separation_m", "min_gap_m", "defender_contact", "wall_contact",
                        "attacker_contact", "spawn_contact", "first_contact_s"}
    assert (s["defender_radius"], s["attacker_radius"], s["walls"]) == (R, R, True)


def test_audit_reads_each_episode_up_to_its_end_only() -> None:
    """A recording repeats a finished episode's last frame; the audit stops at the end step, and judges
    the capture at the end step as no contact."""
    B, T = 2, 4
    dp = np.zeros((B, T, 2, 2))
    dp[:, :, 1] = [0.0, 1.0]
    ap = np.full((B, T, 2), 5.0)
    ap[0, 2] = [0.0, 0.15]  # episode 0 ends at step 2 in a capture touching defender 0
    dp[1, 3, 1] = [0.0, 0.1]  # episode 1 ends at step 2; step 3 (past its end) would be a contact
    tally = audit_positions(dp, ap, [CAP, int(Outcome.TIMEOUT)], [2, 2], ContactTally.empty(B, R, R))
    assert not tally.any_contact.any()
    np.testing.assert_array_equal(tally.min_separation, [1.0, 1.0])


# --- the simulator's tally, evaluate's report ------------------------------------------------------------


def test_run_batch_tally_agrees_with_an_audit_of_its_recording(lab: Config) -> None:
    res = run_batch(lab, make_policy("schedule", lab), 6, 0, 6, record=True, contacts=True, kernel="numpy")
    live, traj = res.contacts, res.trajectories
    assert live is not None and traj is not None
    audit = audit_positions(traj.defender_pos, traj.attacker_pos, traj.outcome, traj.end_step,
                            ContactTally.of(lab, 6))
    # the recording is float32: separations agree to its rounding (~1e-7 relative of metres)
    np.testing.assert_allclose(audit.min_separation, live.min_separation, rtol=1e-6)
    for flag in ("defender_contact", "wall_contact", "attacker_contact", "spawn_contact"):
        np.testing.assert_array_equal(getattr(audit, flag), getattr(live, flag), err_msg=flag)
    assert not live.spawn_contact.any()  # the spawn keeps bodies apart (tests/test_spawn_bodies.py)


def test_evaluate_reports_contacts_in_json_and_summary(lab: Config) -> None:
    r = evaluate(lab, "schedule", 6, 5, seed=2, progress=False, batch_size=2)
    data = json.loads(json.dumps(r.to_json()))
    c = data["contacts"]
    assert c["defender_radius"] == R and c["walls"] is True
    assert c["min_separation_m"] == pytest.approx(r.min_separation_m, abs=0.0)
    assert c["min_gap_m"] == pytest.approx(c["min_separation_m"] - 2 * R, abs=1e-12)  # abs: float rounding
    assert all(len(v) == 5 for v in c["per_episode"].values())
    assert c["defender_contact_episodes"] == sum(c["per_episode"]["defender_contact"])
    lines = "\n".join(r.summary_lines())
    assert "min defender separation" in lines and "episodes with a contact: defender-defender" in lines
    whole = evaluate(lab, "schedule", 6, 5, seed=2, progress=False)  # any chunking, the same episodes
    assert whole.contacts is not None and r.contacts is not None
    np.testing.assert_array_equal(whole.contacts.min_separation, r.contacts.min_separation)
    np.testing.assert_array_equal(whole.contacts.defender_contact, r.contacts.defender_contact)


def test_points_report_a_separation_and_no_contact(cfg: Config) -> None:
    r = evaluate(cfg.replace(**{"world.timeout_s": "6"}), "schedule", 4, 3, seed=0, progress=False)
    c = r.to_json()["contacts"]
    assert c["min_separation_m"] is not None and c["min_separation_m"] > 0
    assert c["contact_episodes"] == 0 and c["wall_contact_episodes"] is None


# --- trajectory files ------------------------------------------------------------------------------------


def _tiny(defender_radius: float = R, attacker_radius: float = R) -> Trajectories:
    """Two episodes of 2 defenders, 3 steps: episode 0 touches at step 1 (0.2 m apart), episode 1 never."""
    dp = np.zeros((2, 3, 2, 2), dtype=np.float32)
    dp[:, :, 1] = [0.0, 0.5]
    dp[0, 1, 1] = [0.0, 0.2]
    ap = np.full((2, 3, 2), 1.5, dtype=np.float32)
    theta = np.zeros((2, 3, 2, 5), np.float32)
    return Trajectories(dt=0.5, t=np.arange(3) * 0.5, defender_pos=dp, defender_vel=np.zeros_like(dp),
                        attacker_pos=ap, attacker_vel=np.zeros_like(ap), theta=theta,
                        outcome=np.array([0, 0]), end_step=np.array([2, 2]), defender_radius=defender_radius,
                        attacker_radius=attacker_radius, margin=0.02)


def test_trajectory_files_carry_the_radii(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    _tiny().save(str(path))
    back = Trajectories.load(str(path))
    assert (back.defender_radius, back.attacker_radius, back.margin) == (R, R, 0.02)
    assert isinstance(back.defender_radius, float)


def test_an_old_trajectory_file_without_radii_loads_as_points(tmp_path: Path) -> None:
    path = tmp_path / "old.npz"
    arrays = {k: v for k, v in _tiny().__dict__.items() if k not in (*Trajectories.BODY_KEYS, "config_json")}
    np.savez_compressed(path, **arrays)  # the format before bodies
    old = Trajectories.load(str(path))
    assert (old.defender_radius, old.attacker_radius, old.margin) == (0.0, 0.0, 0.0)
    np.testing.assert_array_equal(old.defender_pos, _tiny().defender_pos)


# --- the audit command -----------------------------------------------------------------------------------


def test_contacts_command_audits_a_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path, js = tmp_path / "t.npz", tmp_path / "c.json"
    _tiny().save(str(path))
    status = main(["contacts", str(path), "--json", str(js), "--per-episode"])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "defender radius 0.105 m (the file's)" in out
    assert "episodes with a defender contact: 1/2 (50.0%)" in out
    assert "episodes with overlapping spawns (a contact at step 0): 0/2 (0.0%)" in out
    assert "episodes with a wall contact: n/a (the file holds no configuration)" in out
    assert "first contact: earliest 0.50 s" in out
    assert "episode 0: min separation 0.2000 m, contacts defender, first at 0.50 s" in out
    data = json.loads(js.read_text())
    assert data["episodes"] == 2 and data["defender_contact_episodes"] == 1
    assert data["per_episode"]["min_separation_m"] == pytest.approx([0.2, 0.5], abs=1e-7)  # abs: float32
    assert main(["contacts", str(path), "--fail-on-contact"]) == 1  # a contact: status 1
    capsys.readouterr()
    status = main(["contacts", str(path), "--radius", "0.09", "--fail-on-contact"])  # 0.2 m > 0.18 m
    out, _ = capsys.readouterr()
    assert status == 0 and "defender radius 0.09 m (given)" in out and "defender contact: 0/2" in out


def test_contacts_command_reads_walls_from_the_stored_configuration(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, lab: Config) -> None:
    traj = _tiny()
    traj.defender_pos[1, 2, 0] = [1.95, 0.0]  # 0.05 m from the lab's wall at x = 2 m
    traj.config_json = json.dumps(lab.to_dict())
    path = tmp_path / "t.npz"
    traj.save(str(path))
    assert main(["contacts", str(path)]) == 0
    out, _ = capsys.readouterr()
    assert "episodes with a wall contact: 1/2 (50.0%)" in out


@pytest.mark.parametrize(("argv", "needle"), [
    (["contacts", "no_such.npz"], "no such file"),
    (["contacts", "{file}", "--radius", "-1"], "--radius -1.0: must be a finite radius"),
    (["contacts", "{junk}"], "not a trajectories file"),
])
def test_contacts_command_refuses_bad_input_in_one_line(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, argv: list[str], needle: str) -> None:
    good, junk = tmp_path / "t.npz", tmp_path / "junk.npz"
    _tiny().save(str(good))
    junk.write_bytes(b"not an archive")
    status = main([a.format(file=good, junk=junk) for a in argv])
    _, err = capsys.readouterr()
    assert status == 2 and needle in err and len(err.strip().splitlines()) == 1


# --- plots -----------------------------------------------------------------------------------------------


def test_plots_draw_bodies_at_their_radius(lab: Config, cfg: Config) -> None:
    traj = _tiny()
    fig = trajectories_figure(traj, 0, lab)
    bodies = [p for p in fig.axes[0].patches if isinstance(p, Circle) and p.get_gid() == BODY_GID]
    assert len(bodies) == 2 * 3  # each defender and the attacker, at the start and at the end
    assert sorted(b.radius for b in bodies) == [R] * 6
    centres = {tuple(np.round(b.center, 6)) for b in bodies}
    assert (0.0, 0.5) in centres and (1.5, 1.5) in centres
    attacker_only = trajectories_figure(_tiny(0.0), 0, cfg)  # the paper's points but a body on the attacker
    drawn = [p for p in attacker_only.axes[0].patches if p.get_gid() == BODY_GID]
    assert len(drawn) == 2 and all(isinstance(p, Circle) and p.radius == R for p in drawn)
    points = trajectories_figure(_tiny(0.0, 0.0), 0, cfg)
    assert [p for p in points.axes[0].patches if p.get_gid() == BODY_GID] == []
