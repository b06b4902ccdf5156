"""The IK benchmark: the paper's grasp targets and random reachable poses, every solver on the same targets.

Grasp targets follow the paper's experiment: an object (the grasp cylinder, 0.14 m high, standing on the table top
at z 0.80 m) anywhere on the right half of the table (x 0..1 m, y -1..0 m), and the right tool frame at the object's
centre at mid-height with the NICOL paper's grasp orientation (fingers along +x, palm sideways). Some of those
positions no arm can reach; as in the paper a target counts as reachable when some solver reached it, and success is
reported both over all targets and over the reachable ones. Random reachable poses are forward kinematics of uniform
random joints of both arms, kept when the tool is above the table; they are solved at TRAC-IK's strict tolerance
(1e-5 m and 1e-5 rad). Unreachable poses (1.2 to 1.6 m from the shoulder) time how soon a solver says so. The
reachability map repeats the grasp targets on a grid for 6, 7 and 8 active joints.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw
from scipy.spatial.transform import Rotation

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.grasp_rotations import PAPER_GRASP_ROTATION_RIGHT
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import SIDES, Side, arm_joint_names, arm_tool_frame
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.skills.ik.base import PAPER, STRICT, IKResult, IKTarget, IKTolerance, make_solver
from nicol.skills.ik.chain import ArmChain, arm_reach
from nicol.skills.ik.gaikpy import GAIKPySolver

GRASP_OBJECT_HEIGHT_M = 0.14
GRASP_AREA_X_M = (0.0, 1.0)
GRASP_AREA_Y_M = (-1.0, 0.0)  # the right half of the table: the right arm's side
# r_tool0's world rotation in the grasp pose (the NICOL paper's); the left arm mirrors it in y.

Progress = Callable[[], None]


def grasp_orientation_xyzw(side: Side) -> tuple[float, float, float, float]:
    rotation = PAPER_GRASP_ROTATION_RIGHT
    if side == "left":
        mirror = np.diag([1.0, -1.0, 1.0])
        rotation = mirror @ rotation @ mirror
    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    return float(x), float(y), float(z), float(w)


def grasp_target(x_m: float, y_m: float, side: Side = "right") -> IKTarget:
    """The tool pose grasping the object standing at table position (x, y)."""
    z_m = TABLE_TOP_Z_M + GRASP_OBJECT_HEIGHT_M / 2.0
    return IKTarget(side, (x_m, y_m, z_m), grasp_orientation_xyzw(side))


def grasp_targets(count: int, rng: np.random.Generator) -> list[IKTarget]:
    """Object positions uniform over the right half of the table."""
    xs = rng.uniform(*GRASP_AREA_X_M, size=count)
    ys = rng.uniform(*GRASP_AREA_Y_M, size=count)
    return [grasp_target(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]


def random_reachable_targets(count: int, rng: np.random.Generator) -> list[IKTarget]:
    """FK of uniform random joints, arms alternating, kept when the tool frame is above the table top."""
    chains = {side: ArmChain(side) for side in SIDES}
    targets: list[IKTarget] = []
    while len(targets) < count:
        side = SIDES[len(targets) % 2]
        position, rotation = chains[side].pose(chains[side].random_joints(rng))
        if position[2] < TABLE_TOP_Z_M:
            continue
        targets.append(_target(side, position, Rotation.from_matrix(rotation)))
    return targets


def _target(side: Side, position: FloatArray, rotation: Rotation) -> IKTarget:
    x, y, z, w = rotation.as_quat()
    return IKTarget(
        side, (float(position[0]), float(position[1]), float(position[2])), (float(x), float(y), float(z), float(w))
    )


UNREACHABLE_DISTANCE_M = (1.2, 1.6)  # from the shoulder: beyond either arm's reach (about 0.92 m)


def unreachable_targets(count: int, rng: np.random.Generator) -> list[IKTarget]:
    """Poses no arm reaches: 1.2 to 1.6 m from the shoulder in a uniform direction, above the table top, with a
    uniform orientation; arms alternating."""
    shoulders = {side: arm_reach(side).shoulder_m for side in SIDES}
    targets: list[IKTarget] = []
    while len(targets) < count:
        side = SIDES[len(targets) % 2]
        direction = rng.normal(size=3)
        position = shoulders[side] + rng.uniform(*UNREACHABLE_DISTANCE_M) * direction / np.linalg.norm(direction)
        if position[2] < TABLE_TOP_Z_M:
            continue
        targets.append(_target(side, position, Rotation.random(random_state=rng)))
    return targets


@dataclass(frozen=True)
class SolverRun:
    solver: str
    target_set: str
    tolerance: IKTolerance
    results: tuple[IKResult, ...]
    targets: tuple[IKTarget, ...] = ()


def run_solver(
    name: str,
    targets: Sequence[IKTarget],
    tolerance: IKTolerance,
    budget_s: float,
    seed: int,
    target_set: str,
    progress: Progress | None = None,
) -> SolverRun:
    """One solver over all targets (one solver instance per arm, seeded alike)."""
    solvers = {side: make_solver(name, side, np.random.default_rng(seed)) for side in SIDES}
    results = []
    try:
        for target in targets:
            results.append(solvers[target.side].solve(target, budget_s=budget_s, tolerance=tolerance))
            if progress is not None:
                progress()
    finally:
        for solver in solvers.values():
            solver.close()
    return SolverRun(name, target_set, tolerance, tuple(results), tuple(targets))


@dataclass(frozen=True)
class UnreachableRun:
    """One solver on poses no arm reaches: how many it answered not reached, and the wall time of all solves."""

    solver: str
    targets: int
    not_reached: int
    refused_at_once: int  # answered by the reach bound, without a search
    wall_s: float


def run_unreachable(
    name: str, targets: Sequence[IKTarget], tolerance: IKTolerance, budget_s: float, seed: int
) -> UnreachableRun:
    """Every target solved in turn on the wall clock (the solvers built before the clock starts)."""
    solvers = {side: make_solver(name, side, np.random.default_rng(seed)) for side in SIDES}
    try:
        started = time.perf_counter()
        results = [solvers[target.side].solve(target, budget_s=budget_s, tolerance=tolerance) for target in targets]
        wall_s = time.perf_counter() - started
    finally:
        for solver in solvers.values():
            solver.close()
    not_reached = sum(not result.reached for result in results)
    refused = sum(result.out_of_reach is not None for result in results)
    return UnreachableRun(name, len(targets), not_reached, refused, wall_s)


@dataclass(frozen=True)
class Summary:
    solver: str
    target_set: str
    targets: int
    reachable: int
    success_pct: float
    success_reachable_pct: float
    success_by_others_pct: float  # over the targets some other solver reached: reachable without this one's word
    position_error_mean_mm: float
    position_error_median_mm: float
    orientation_error_mean_deg: float
    orientation_error_median_deg: float
    time_mean_ms: float
    time_median_ms: float
    time_p95_ms: float


def summarise(runs: Sequence[SolverRun]) -> list[Summary]:
    """Per run: success over all and over reachable targets (reached by any solver of its set).

    Errors are those of the answers given (a solver without an answer has no error to show); times are those of
    the reachable targets.
    """
    reached_by = [np.array([result.reached for result in run.results]) for run in runs]
    summaries = []
    for index, run in enumerate(runs):
        reached = reached_by[index]
        same_set = [other for other, peer in enumerate(runs) if peer.target_set == run.target_set]
        reachable = np.logical_or.reduce([reached_by[other] for other in same_set])
        others = [reached_by[other] for other in same_set if other != index]
        by_others = np.logical_or.reduce(others) if others else np.zeros_like(reached)
        answered = [result for result in run.results if result.joints_rad is not None]
        positions_mm = np.array([result.position_error_m * 1000.0 for result in answered])
        angles_deg = np.array([result.orientation_error_deg for result in answered])
        # Times over the reachable targets, as the paper's data sets held only those (a miss costs the budget).
        times_ms = np.array([result.time_s * 1000.0 for result in run.results])[reachable]
        summaries.append(
            Summary(
                solver=run.solver,
                target_set=run.target_set,
                targets=len(run.results),
                reachable=int(reachable.sum()),
                success_pct=100.0 * float(reached.mean()) if len(reached) else math.nan,
                success_reachable_pct=100.0 * float(reached[reachable].mean()) if reachable.any() else math.nan,
                success_by_others_pct=100.0 * float(reached[by_others].mean()) if by_others.any() else math.nan,
                position_error_mean_mm=_stat(np.mean, positions_mm),
                position_error_median_mm=_stat(np.median, positions_mm),
                orientation_error_mean_deg=_stat(np.mean, angles_deg),
                orientation_error_median_deg=_stat(np.median, angles_deg),
                time_mean_ms=_stat(np.mean, times_ms),
                time_median_ms=_stat(np.median, times_ms),
                time_p95_ms=_stat(lambda values: np.percentile(values, 95), times_ms),
            )
        )
    return summaries


def _stat(function: Callable[[FloatArray], object], values: FloatArray) -> float:
    return float(function(values)) if len(values) else math.nan  # type: ignore[arg-type]


def markdown_table(summaries: Sequence[Summary]) -> str:
    header = (
        "| set | solver | success % (all) | success % (reachable) | success % (reached by another solver) "
        "| pos. error mean / median [mm] | orient. error mean / median [deg] "
        "| time mean / median / p95 [ms], reachable targets |\n"
        "|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for s in summaries:
        rows.append(
            f"| {s.target_set} ({s.reachable}/{s.targets} reachable) | {s.solver} | {s.success_pct:.1f} "
            f"| {s.success_reachable_pct:.1f} | {s.success_by_others_pct:.1f} "
            f"| {s.position_error_mean_mm:.4f} / {s.position_error_median_mm:.4f} "
            f"| {s.orientation_error_mean_deg:.4f} / {s.orientation_error_median_deg:.4f} "
            f"| {s.time_mean_ms:.1f} / {s.time_median_ms:.1f} / {s.time_p95_ms:.1f} |"
        )
    return header + "\n".join(rows) + "\n"


# --- reachability map ---------------------------------------------------------------------------------------------

ACTIVE_JOINT_COUNTS = (6, 7, 8)


@dataclass(frozen=True)
class ReachabilityMap:
    xs_m: FloatArray
    ys_m: FloatArray
    accepted: dict[int, npt.NDArray[np.bool_]]  # active joints -> (len(ys), len(xs)) grid

    def coverage_pct(self, active_joints: int) -> float:
        return 100.0 * float(self.accepted[active_joints].mean())


def reachability_map(grid_points: int, budget_s: float, seed: int, progress: Progress | None = None) -> ReachabilityMap:
    """GAIKPy on a grid of grasp positions for 6, 7 and 8 active joints: which the paper's criterion accepts."""
    xs = np.linspace(*GRASP_AREA_X_M, grid_points)
    ys = np.linspace(*GRASP_AREA_Y_M, grid_points)
    accepted: dict[int, npt.NDArray[np.bool_]] = {}
    for count in ACTIVE_JOINT_COUNTS:
        solver = GAIKPySolver("right", np.random.default_rng(seed), active_joints=count)
        grid = np.zeros((len(ys), len(xs)), dtype=bool)
        for row, y in enumerate(ys):
            for column, x in enumerate(xs):
                grid[row, column] = solver.solve(
                    grasp_target(float(x), float(y)), budget_s=budget_s, tolerance=PAPER
                ).reached
                if progress is not None:
                    progress()
        accepted[count] = grid
    return ReachabilityMap(xs, ys, accepted)


def render_map(reach: ReachabilityMap, cell_px: int = 16) -> Image.Image:
    """Three top views of the right half of the table (x up, the robot at the bottom edge, the table's centre line
    on the left): green reached, red not."""
    rows, columns = reach.accepted[ACTIVE_JOINT_COUNTS[0]].shape
    margin, title_px = 10, 18
    panel_w, panel_h = rows * cell_px, columns * cell_px  # y runs across, x upwards
    width = len(ACTIVE_JOINT_COUNTS) * (panel_w + margin) + margin
    image = Image.new("RGB", (width, panel_h + title_px + 2 * margin), "white")
    draw = ImageDraw.Draw(image)
    for panel, count in enumerate(ACTIVE_JOINT_COUNTS):
        left = margin + panel * (panel_w + margin)
        top = margin + title_px
        draw.text((left, margin // 2), f"{count} joints: {reach.coverage_pct(count):.0f} %", fill="black")
        grid = reach.accepted[count]
        for row in range(rows):  # row = y index, column = x index; seen from above: x upwards, +y to the left
            for column in range(columns):
                colour = (40, 170, 60) if grid[row, column] else (210, 60, 50)
                px = left + (rows - 1 - row) * cell_px
                py = top + (columns - 1 - column) * cell_px
                draw.rectangle((px + 1, py + 1, px + cell_px - 2, py + cell_px - 2), fill=colour)
    return image


# --- speed and precision against TRAC-IK, scored on an independent model -------------------------------------------

BASELINE = "trac-ik"


@dataclass(frozen=True)
class Score:
    """One answer measured on placo's model of the URDF (pinocchio), not on the `ArmChain` the solvers use."""

    position_error_m: float
    angle_rad: float  # the angle of the rotation between tool and goal
    axis_angles_sum_deg: float  # the paper's measure: the angles between the x, y and z axes of tool and goal, summed
    within_limits: bool

    def meets_paper(self) -> bool:
        return self.position_error_m <= PAPER.position_m and self.axis_angles_sum_deg <= PAPER.orientation_deg

    def meets_strict(self) -> bool:
        return self.position_error_m <= STRICT.position_m and math.degrees(self.angle_rad) <= STRICT.orientation_deg


class IndependentScorer:
    """Forward kinematics of the generated URDF through placo, and the joint limits of the kinematics table."""

    def __init__(self) -> None:
        self.kinematics = Kinematics()
        self.limits = {side: self.kinematics.limits(arm_joint_names(side)) for side in SIDES}

    def score(self, target: IKTarget, joints_rad: FloatArray | None) -> Score | None:
        """None when there is no answer."""
        if joints_rad is None:
            return None
        self.kinematics.set_arm(target.side, [float(value) for value in joints_rad])
        pose = self.kinematics.frame_pose(arm_tool_frame(target.side))
        position_error = float(np.linalg.norm(pose[:3, 3] - np.asarray(target.position_m)))
        lower, upper = self.limits[target.side]
        within = bool(np.all(joints_rad >= lower) and np.all(joints_rad <= upper))
        if target.orientation_xyzw is None:
            return Score(position_error, 0.0, 0.0, within)
        goal = Rotation.from_quat(target.orientation_xyzw).as_matrix()
        relative = goal.T @ pose[:3, :3]
        angle = float(Rotation.from_matrix(relative).magnitude())
        axis_cosines = np.clip(np.sum(goal * pose[:3, :3], axis=0), -1.0, 1.0)
        return Score(position_error, angle, float(np.degrees(np.arccos(axis_cosines)).sum()), within)


@dataclass(frozen=True)
class SpeedRow:
    """One solver on both sets, scored independently: success over the reachable targets, time per solve."""

    solver: str
    grasp_paper_pct: float
    grasp_strict_pct: float
    random_paper_pct: float
    random_strict_pct: float
    random_median_ms: float
    random_p95_ms: float
    grasp_median_ms: float  # over the reachable grasp targets
    grasp_p95_ms: float
    outside_limits: int  # answers with a joint outside its limits, both sets
    batch_targets_per_s: float  # the random set with the batch's workers


def _percent(flags: npt.NDArray[np.bool_]) -> float:
    return 100.0 * float(flags.mean()) if len(flags) else math.nan


def speed_rows(
    grasp: dict[str, SolverRun],
    random_runs: dict[str, SolverRun],
    throughput: dict[str, float],
    scorer: IndependentScorer,
) -> tuple[list[SpeedRow], int]:
    """The rows, and how many grasp targets are reachable (met the paper criterion for some solver)."""
    scores: dict[str, dict[str, list[Score | None]]] = {"grasp": {}, "random": {}}
    for set_name, runs in (("grasp", grasp), ("random", random_runs)):
        for name, run in runs.items():
            targets = run.targets
            scores[set_name][name] = [
                scorer.score(target, result.joints_rad) for target, result in zip(targets, run.results, strict=True)
            ]

    def flags(set_name: str, name: str, strict: bool) -> npt.NDArray[np.bool_]:
        return np.array(
            [s is not None and (s.meets_strict() if strict else s.meets_paper()) for s in scores[set_name][name]]
        )

    reachable = np.logical_or.reduce([flags("grasp", name, False) for name in grasp]) if grasp else np.zeros(0, bool)
    rows = []
    for name in random_runs:
        random_times = np.array([result.time_s * 1000.0 for result in random_runs[name].results])
        grasp_times = np.array([result.time_s * 1000.0 for result in grasp[name].results])[reachable]
        outside = sum(1 for set_name in scores for s in scores[set_name][name] if s is not None and not s.within_limits)
        rows.append(
            SpeedRow(
                solver=name,
                grasp_paper_pct=_percent(flags("grasp", name, False)[reachable]),
                grasp_strict_pct=_percent(flags("grasp", name, True)[reachable]),
                random_paper_pct=_percent(flags("random", name, False)),
                random_strict_pct=_percent(flags("random", name, True)),
                random_median_ms=_stat(np.median, random_times),
                random_p95_ms=_stat(lambda values: np.percentile(values, 95), random_times),
                grasp_median_ms=_stat(np.median, grasp_times),
                grasp_p95_ms=_stat(lambda values: np.percentile(values, 95), grasp_times),
                outside_limits=outside,
                batch_targets_per_s=throughput.get(name, math.nan),
            )
        )
    return rows, int(reachable.sum())


def speed_table(
    rows: Sequence[SpeedRow], reachable_grasp: int, grasp_count: int, random_count: int, workers: int
) -> str:
    header = (
        f"| solver | grasp, paper criterion ({reachable_grasp}/{grasp_count} reachable) | grasp at 1e-5 "
        f"| random, paper criterion ({random_count}) | random at 1e-5 | random: median / p95 per solve [ms] "
        f"| grasp (reachable): median / p95 [ms] | joints outside limits | batch, {workers} workers [targets/s] |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r.solver} | {r.grasp_paper_pct:.1f} % | {r.grasp_strict_pct:.1f} % | {r.random_paper_pct:.1f} % "
        f"| {r.random_strict_pct:.1f} % | {r.random_median_ms:.2f} / {r.random_p95_ms:.2f} "
        f"| {r.grasp_median_ms:.2f} / {r.grasp_p95_ms:.2f} | {r.outside_limits} | {r.batch_targets_per_s:.0f} |"
        for r in rows
    ]
    return header + "\n".join(lines) + "\n"


def ratio_lines(rows: Sequence[SpeedRow], baseline: str = BASELINE) -> list[str]:
    """Each solver against the baseline of the same run: time and throughput ratios."""
    base = next((row for row in rows if row.solver == baseline), None)
    if base is None:
        return []
    lines = []
    for row in rows:
        if row.solver == baseline:
            continue
        lines.append(
            f"{row.solver} / {baseline}: random median time x{row.random_median_ms / base.random_median_ms:.2f}, "
            f"p95 x{row.random_p95_ms / base.random_p95_ms:.2f}, "
            f"success at 1e-5 {row.random_strict_pct - base.random_strict_pct:+.1f} points, "
            f"batch throughput x{row.batch_targets_per_s / base.batch_targets_per_s:.2f}"
        )
    return lines
