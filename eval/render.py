"""Episodes drawn frame by frame: the map (drivable area, lane lines), the traffic lights (a bar per
controlled link at its stop line, coloured by its state), the agents, the ego, the plan's candidates
coloured by constraint value with the chosen one on top, and the two agents the planner attended to
most, circled (a larger circle is more attention; learned planner only).

The steps come from the results store when the batch ran with ``--steps``; otherwise the episode is run
again from its spec in DIR/config.json (episodes are deterministic under their spec, so the re-run is the
same episode). Frames are image arrays (H, W, 3); a GIF is a list of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from eval.figures import figure_to_array, new_figure
from eval.store import EpisodeSteps, ResultsStore
from sumo_scenarios.errors import DataError
from sumo_scenarios.geometry import box_corners, make_boxes

VIEW_HALF_WIDTH_M = 40.0
"""Half the side of the square view around the ego: an intersection and its approaches."""
FRAME_SIZE_IN = 6.4
ATTENTION_RADIUS_M = 6.0
ATTENTION_MIN_RADIUS_M = 2.5
"""The most attended agent's circle has ATTENTION_RADIUS_M; the other's area is in proportion to its
weight (weights are a softmax over hundreds of polylines, so their ratio, not their size, is what shows),
but never below ATTENTION_MIN_RADIUS_M."""
DEFAULT_EVERY = 2
DEFAULT_FPS = 10.0
COLOURS = {"road": "#d9d9d9", "edge": "#808080", "lane": "white", "agent": "#4c72b0", "ego": "#c44e52", "chosen": "#1f1f1f",
           "attention": "#8172b3"}
SIGNAL_COLOURS = {"r": "#d62728", "u": "#ff7f0e", "y": "#ffbf00", "g": "#2ca02c", "G": "#2ca02c", "s": "#98df8a",
                  "o": "#bbbbbb", "O": "#bbbbbb"}
"""A traffic-light link's colour by its state (SUMO's characters: red, red-amber, amber, green, off)."""
SIGNAL_MARK_M = 2.5
"""A link's light is drawn as a short bar from its stop line into the junction, along its movement."""


@dataclass(frozen=True)
class LoadedEpisode:
    """What a drawing needs: the steps, the road map, a title, and whether the steps were re-run."""

    steps: EpisodeSteps
    roadmap: object
    title: str
    rerun: bool


def parse_episode_ref(ref: str) -> tuple[Path, str]:
    """``DIR:KEY`` as (DIR, KEY); keys hold no ':', so a DIR with one still parses."""
    directory, sep, key = ref.rpartition(":")
    if not sep or not directory or not key:
        raise DataError("--episode", None, "DIR:KEY (KEY a column 'key' of DIR/episodes.parquet)", repr(ref))
    return Path(directory), key


def load_episode(results_dir: str | Path, key: str) -> LoadedEpisode:
    """The steps of episode ``key`` (stored, or re-run from its spec) and its scenario's road map."""
    from eval.batch import EpisodeSpec, rerun_spec
    from sumo_scenarios.catalog import resolve_scenario

    store = ResultsStore(results_dir)
    specs = store.read_config().get("episodes", {})
    if key not in specs:
        known = ", ".join(sorted(specs)[:5]) or "none"
        raise DataError(store.config_path, "episodes", f"an episode key of this batch (e.g. {known})", repr(key))
    spec = EpisodeSpec.from_dict(specs[key])
    recording, _ = resolve_scenario(spec.scenario_ref, cache=spec.cache)
    title = f"{spec.scenario_id} | {spec.planner.label} | {spec.traffic} | seed {spec.seed}"
    if store.has_steps(key):
        return LoadedEpisode(store.read_steps(key), recording.roadmap, title, rerun=False)
    outcome = rerun_spec(spec)
    if outcome.steps is None:
        raise DataError(key, "status", "an episode that runs, to draw it",
                        f"{outcome.row['error_type']}: {outcome.row['error']}")
    return LoadedEpisode(outcome.steps, recording.roadmap, title, rerun=True)


def attention_radius_m(weight: float, top_weight: float) -> float:
    """The circle around an attended agent: ATTENTION_RADIUS_M for the most attended one, an area in
    proportion to the weight for the other, at least ATTENTION_MIN_RADIUS_M."""
    share = weight / top_weight if top_weight > 0 else 0.0
    return max(ATTENTION_MIN_RADIUS_M, ATTENTION_RADIUS_M * float(np.sqrt(share)))


def _polygon_path(poly):
    from matplotlib.path import Path as MplPath

    rings = [np.asarray(poly.exterior.coords)[:, :2]] + [np.asarray(r.coords)[:, :2] for r in poly.interiors]
    verts = np.concatenate(rings)
    codes = np.concatenate([[MplPath.MOVETO] + [MplPath.LINETO] * (len(r) - 2) + [MplPath.CLOSEPOLY] for r in rings])
    return MplPath(verts, codes)


class EpisodeCanvas:
    """One figure with the map drawn once; ``frame(step)`` adds the moving parts, renders, removes them."""

    def __init__(self, steps: EpisodeSteps, roadmap, title: str = ""):
        from matplotlib.cm import ScalarMappable
        from matplotlib.collections import LineCollection
        from matplotlib.colors import Normalize
        from matplotlib.patches import PathPatch

        self.steps = steps
        self.title = title
        self.fig = new_figure(FRAME_SIZE_IN, FRAME_SIZE_IN)
        self.ax = self.fig.add_axes((0.06, 0.05, 0.78, 0.88))
        self.ax.set_aspect("equal")
        self.ax.set_facecolor("#f5f5f0")
        self.cmap = "RdYlGn"
        self.norm = Normalize(0.0, 1.0)
        xy = steps.ego_states[:, :2]
        lo, hi = xy.min(axis=0) - VIEW_HALF_WIDTH_M, xy.max(axis=0) + VIEW_HALF_WIDTH_M
        area = shapely.clip_by_rect(roadmap.drivable_area, lo[0], lo[1], hi[0], hi[1])
        for poly in getattr(area, "geoms", [area]):
            if poly.geom_type == "Polygon" and not poly.is_empty:
                self.ax.add_patch(PathPatch(_polygon_path(poly), facecolor=COLOURS["road"], edgecolor=COLOURS["edge"],
                                           linewidth=1.0, zorder=0))
        window = shapely.box(lo[0], lo[1], hi[0], hi[1])
        lines = []
        for lane in roadmap.lanes.values():
            if lane.drivable and not lane.internal and shapely.intersects(window, shapely.LineString(lane.shape)):
                lines.extend(lane.boundaries())
        self.ax.add_collection(LineCollection(lines, colors=COLOURS["lane"], linewidths=0.8, zorder=1))
        self.signal_bars = signal_bars(roadmap)
        cax = self.fig.add_axes((0.87, 0.25, 0.03, 0.5))
        self.fig.colorbar(ScalarMappable(norm=self.norm, cmap=self.cmap), cax=cax, label="constraint value c")
        self._moving: list = []

    def _add(self, artist):
        self._moving.append(artist)
        return artist

    def frame(self, step: int) -> np.ndarray:
        """The picture at ``step`` (an index into the steps)."""
        from matplotlib.collections import LineCollection, PolyCollection
        from matplotlib.patches import Circle

        s = self.steps
        ax = self.ax
        if s.signal_states.shape[1] == len(self.signal_bars) and len(self.signal_bars):
            colours = [SIGNAL_COLOURS.get(c, SIGNAL_COLOURS["O"]) for c in s.signal_states[step]]
            ax.add_collection(self._add(LineCollection(list(self.signal_bars), colors=colours, linewidths=4.0,
                                                       zorder=2.5)))
        valid = s.agent_valid[:, step]
        boxes = make_boxes(*s.agent_states[valid, step, :3].T, *s.agent_sizes[valid].T)
        ax.add_collection(self._add(PolyCollection(box_corners(boxes), facecolors=COLOURS["agent"],
                                                   edgecolors="black", linewidths=0.5, zorder=3)))
        ego = s.ego_states[step]
        ego_box = make_boxes(*ego[:3], *s.ego_size)
        ax.add_collection(self._add(PolyCollection([box_corners(ego_box)], facecolors=COLOURS["ego"],
                                                   edgecolors="black", linewidths=0.8, zorder=4)))
        i = s.plan_index(step)
        if i is not None:
            n = int(s.n_candidates[i])
            cand = s.candidates[i, :n, :, :2]
            ax.add_collection(self._add(LineCollection(list(cand), array=s.constraints[i, :n], cmap=self.cmap,
                                                       norm=self.norm, linewidths=1.8, zorder=2)))
            chosen = cand[int(s.chosen[i])]
            self._add(ax.plot(chosen[:, 0], chosen[:, 1], color=COLOURS["chosen"], lw=2.4, zorder=5)[0])
            ids = list(s.agent_ids)
            top = np.nanmax(s.attention_weights[i], initial=0.0)
            for agent_id, weight in zip(s.attention_ids[i], s.attention_weights[i], strict=True):
                if agent_id and agent_id in ids and s.agent_valid[ids.index(agent_id), step]:
                    x, y = s.agent_states[ids.index(agent_id), step, :2]
                    radius = attention_radius_m(float(weight), float(top))
                    ax.add_patch(self._add(Circle((x, y), radius, fill=False, lw=2, color=COLOURS["attention"],
                                                  zorder=6)))
                    self._add(ax.text(x + radius, y + radius, f"{weight:.2f}", fontsize=7,
                                      color=COLOURS["attention"], zorder=6))
        ax.set_xlim(ego[0] - VIEW_HALF_WIDTH_M, ego[0] + VIEW_HALF_WIDTH_M)
        ax.set_ylim(ego[1] - VIEW_HALF_WIDTH_M, ego[1] + VIEW_HALF_WIDTH_M)
        ax.set_title(f"{self.title}\nt = {s.time_s[step]:.1f} s, step {step}, ego {ego[3]:.1f} m/s", fontsize=8)
        image = figure_to_array(self.fig)
        for artist in self._moving:
            artist.remove()
        self._moving = []
        return image


def signal_bars(roadmap) -> np.ndarray:
    """One segment (L, 2, 2) per traffic-light link: SIGNAL_MARK_M from its stop line along the start
    of its movement (the junction lane, else the lane after it), so that the links of one lane fan
    out by direction."""
    bars = []
    for link in roadmap.signal_links:
        start = roadmap.lanes[link.from_lane].shape[-1]
        lane = roadmap.lanes.get(link.via_lane) if link.via_lane else None
        if lane is None or lane.length_m < 0.5:
            lane = roadmap.lanes[link.to_lane]
        line = shapely.LineString(lane.shape)
        ahead = np.asarray(shapely.line_interpolate_point(line, min(SIGNAL_MARK_M, line.length)).coords[0][:2])
        direction = ahead - np.asarray(lane.shape[0])
        norm = np.hypot(*direction)
        unit = direction / norm if norm > 1e-9 else np.array([1.0, 0.0])
        bars.append([start, start + SIGNAL_MARK_M * unit])
    return np.asarray(bars, dtype=float).reshape(-1, 2, 2)


def snapshot_step(steps: EpisodeSteps, first_collision_step: int = -1) -> int:
    """The step worth one picture: the first collision (counted from the take-over) or else midway
    through the planned part."""
    start = int(steps.plan_steps[0]) if len(steps.plan_steps) else 0
    last = len(steps.time_s) - 1
    if first_collision_step is not None and first_collision_step >= 0:
        return min(start + int(first_collision_step), last)
    return (start + last) // 2


def render_frames(episode: LoadedEpisode, every: int = DEFAULT_EVERY) -> list[np.ndarray]:
    """Every ``every``-th frame of the episode, from the first step to the last."""
    canvas = EpisodeCanvas(episode.steps, episode.roadmap, episode.title)
    return [canvas.frame(k) for k in range(0, len(episode.steps.time_s), max(1, every))]


def write_gif(images: list[np.ndarray], path: str | Path, fps: float = DEFAULT_FPS) -> Path:
    """The frames as an endlessly looping GIF."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, np.stack(images), extension=".gif", duration=1000.0 / fps, loop=0)  # duration in ms
    return path
