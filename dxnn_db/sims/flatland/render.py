"""Replays: record a stretch of a world as frames of plain numbers, then draw them into an animated
GIF with Pillow (no display, no external program).

    frames = record(world, 300, rays=True)
    render_gif(frames, "replay.gif", config=world.config)

Drawing: y points up as in the world. Prey are blue circles, predators red, plants green dots,
poison black dots, each robot with a line from its centre along its heading and its serial beside
it. A robot is drawn at least MIN_ROBOT_PX pixels in radius, so small ones stay visible at a
wide zoom. Serial labels are placed where they overlap no other label and no robot (the first
free spot of eight around the robot, then eight farther out with a leader line back to it).
Recorded rays are thin lines to where they hit, tinted by what they hit; rays that hit nothing
are left out unless `misses=True` (then a faint grey). The spawn areas are shaded (prey and
plants light green, predators light red). A legend under the map, in a FONT_SIZE-pixel font,
gives the frame's caption if it has one (e.g. the run and its evaluation count), the step and
every robot's energy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from PIL import Image, ImageDraw, ImageFont

from .config import PLANT, POISON, PREDATOR, PREY, RAY_ANGLES, FlatlandConfig
from .world import StepReport, World

BACKGROUND = (250, 250, 246)
COLORS = {
    PREY: (40, 90, 220),
    PREDATOR: (215, 40, 40),
    PLANT: (30, 160, 60),
    POISON: (15, 15, 15),
}
AREA_TINT = {PREY: (228, 244, 228), PREDATOR: (248, 228, 228)}
TEXT = (40, 40, 40)
FONT_SIZE = 14
LEGEND_ROW = 19
LEGEND_COLUMN = 165
MIN_ROBOT_PX = 5.0  # least drawn radius of a robot
MIN_ITEM_PX = 2.0  # of a plant or poison
LABEL_PAD = 3.0  # pixels kept clear around a label
MISS = (236, 236, 236)  # a ray that hit nothing, when drawn
# How far beyond the spawn areas the view widens to show robots, as a fraction of the areas'
# extent: one robot that wandered off (late in a long run, say) must not shrink the map to a
# corner. A robot farther away is drawn hollow at the map's edge, with its position.
REACH = 0.5


@dataclass(frozen=True)
class RobotFrame:
    species: str
    serial: int
    x: float
    y: float
    heading: float
    energy: float
    radius: float


@dataclass(frozen=True)
class Frame:
    """The world at the start of a step: what its robots are about to sense."""

    step: int
    robots: tuple[RobotFrame, ...]
    plants: tuple[tuple[float, float], ...]
    poison: tuple[tuple[float, float], ...]
    plant_radius: float
    poison_radius: float
    # (x0, y0, x1, y1, colour code of the hit or of nothing), 5 per robot, when recorded
    rays: tuple[tuple[float, float, float, float, float], ...] = ()
    caption: str = ""  # a line above the legend

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Frame:
        return cls(
            step=d["step"],
            robots=tuple(RobotFrame(**r) for r in d["robots"]),
            plants=tuple(map(tuple, d["plants"])),
            poison=tuple(map(tuple, d["poison"])),
            plant_radius=d["plant_radius"],
            poison_radius=d["poison_radius"],
            rays=tuple(map(tuple, d["rays"])),
            caption=d.get("caption", ""),
        )


def snapshot(world: World, rays: bool = False, caption: str = "") -> Frame:
    """The world now, with every robot's rays (from the observation it senses next) if asked."""
    robots = world.robots()
    segments = []
    if rays:
        obs, limit = world.observations(), world.config.range_limit
        for k, r in enumerate(robots):
            for i, angle in enumerate(RAY_ANGLES):
                reach = obs[k, i] * limit
                a = r.heading + angle
                end = (r.x + reach * math.cos(a), r.y + reach * math.sin(a))
                segments.append((r.x, r.y, *end, float(obs[k, len(RAY_ANGLES) + i])))
    return Frame(
        step=world.step_count,
        robots=tuple(
            RobotFrame(r.species, r.serial, r.x, r.y, r.heading, r.energy, r.radius) for r in robots
        ),
        plants=tuple(map(tuple, world.plants.tolist())),
        poison=tuple(map(tuple, world.poison.tolist())),
        plant_radius=world.config.plant_radius,
        poison_radius=world.config.poison_radius,
        rays=tuple(segments),
        caption=caption,
    )


def record(
    world: World,
    steps: int,
    *,
    every: int = 1,
    rays: bool = False,
    on_step: Callable[[StepReport], None] | None = None,
) -> list[Frame]:
    """Step the world `steps` times; a frame before the first step and after every `every`-th.
    `on_step(report)` runs after each step (e.g. to add replacements for the dead)."""
    frames = [snapshot(world, rays)]
    for i in range(steps):
        report = world.step()
        if on_step is not None:
            on_step(report)
        if (i + 1) % every == 0:
            frames.append(snapshot(world, rays))
    return frames


def _view(frames: Sequence[Frame], config: FlatlandConfig, margin: float) -> tuple[float, ...]:
    """The spawn areas (of the plants and of the species recorded: a world without predators
    needs no room for theirs), widened to every robot of every frame within REACH of them,
    plus a margin."""
    areas = [config.plant_area] + [config.area(s) for s in _species(frames)]
    x0, x1, y0, y1 = (math.inf, -math.inf, math.inf, -math.inf)
    for ax0, ax1, ay0, ay1 in areas:
        x0, x1, y0, y1 = min(x0, ax0), max(x1, ax1), min(y0, ay0), max(y1, ay1)
    reach_x, reach_y = REACH * (x1 - x0), REACH * (y1 - y0)
    low_x, high_x, low_y, high_y = x0 - reach_x, x1 + reach_x, y0 - reach_y, y1 + reach_y
    near = [
        r
        for frame in frames
        for r in frame.robots
        if low_x <= r.x <= high_x and low_y <= r.y <= high_y
    ]
    for r in near:
        x0, x1 = min(x0, r.x - r.radius), max(x1, r.x + r.radius)
        y0, y1 = min(y0, r.y - r.radius), max(y1, r.y + r.radius)
    return x0 - margin, x1 + margin, y0 - margin, y1 + margin


def _species(frames: Sequence[Frame]) -> tuple[str, ...]:
    """The species recorded (both when no robot is)."""
    present = {r.species for frame in frames for r in frame.robots}
    return tuple(s for s in (PREY, PREDATOR) if s in present or not present)


def _ray_color(code: float, config: FlatlandConfig) -> tuple[int, int, int]:
    for kind in (PLANT, POISON, PREY, PREDATOR):
        if code == config.color(kind):
            return tuple((c + 2 * 235) // 3 for c in COLORS[kind])  # a pale tint of the target
    return (225, 225, 225)


def _palette(config: FlatlandConfig) -> Image.Image:
    """Every colour drawn, plus a grey ramp for anti-aliased text and lines."""
    colors = [BACKGROUND, TEXT, (0, 0, 0), (180, 180, 180), (225, 225, 225), MISS]
    colors += [*AREA_TINT.values(), *COLORS.values()]
    colors += [_ray_color(config.color(kind), config) for kind in COLORS]
    colors += [(v, v, v) for v in range(0, 256, 16)]
    colors += [
        tuple((a + b) // 2 for a, b in zip(c, BACKGROUND, strict=True)) for c in COLORS.values()
    ]
    flat = [v for c in colors for v in c]
    palette = Image.new("P", (1, 1))
    palette.putpalette(flat + flat[:3] * (256 - len(colors)))
    return palette


def render_frame(
    frame: Frame,
    config: FlatlandConfig,
    view: tuple[float, float, float, float],
    scale: float,
    font: ImageFont.ImageFont | ImageFont.FreeTypeFont | None = None,
    species: Sequence[str] = (PREY, PREDATOR),
    misses: bool = False,
) -> Image.Image:
    """One frame as an RGB image: the map (the spawn areas of `species` shaded), then the
    legend. `misses`: draw the rays that hit nothing too (faint)."""
    font = font or ImageFont.load_default(size=FONT_SIZE)
    vx0, vx1, vy0, vy1 = view
    width, map_height = round((vx1 - vx0) * scale), round((vy1 - vy0) * scale)
    per_row = max(1, width // LEGEND_COLUMN)
    captions = 1 if frame.caption else 0
    legend_rows = captions + 1 + math.ceil(len(frame.robots) / per_row)
    image = Image.new("RGB", (width, map_height + LEGEND_ROW * legend_rows + 6), BACKGROUND)
    world_map = Image.new("RGB", (width, map_height), BACKGROUND)  # clips what leaves the view
    draw = ImageDraw.Draw(world_map)

    def px(x: float, y: float) -> tuple[float, float]:
        return (x - vx0) * scale, (vy1 - y) * scale

    def disc(x: float, y: float, r: float, fill, outline=None, least: float = MIN_ITEM_PX) -> None:
        cx, cy = px(x, y)
        rr = max(r * scale, least)
        draw.ellipse((cx - rr, cy - rr, cx + rr, cy + rr), fill=fill, outline=outline)

    for kind in species:
        area = config.area(kind)
        (ax, ay), (bx, by) = px(area[0], area[3]), px(area[1], area[2])
        draw.rectangle((ax, ay, bx, by), fill=AREA_TINT[kind])
    for x0, y0, x1, y1, code in frame.rays:
        if code == config.color_nothing:
            if misses:
                draw.line((*px(x0, y0), *px(x1, y1)), fill=MISS, width=1)
            continue
        draw.line((*px(x0, y0), *px(x1, y1)), fill=_ray_color(code, config), width=1)
    for kind, points, radius in (
        (PLANT, frame.plants, frame.plant_radius),
        (POISON, frame.poison, frame.poison_radius),
    ):
        for x, y in points:
            disc(x, y, radius, COLORS[kind])
    on_map = [r for r in frame.robots if vx0 <= r.x <= vx1 and vy0 <= r.y <= vy1]
    drawn = {id(r): max(r.radius * scale, MIN_ROBOT_PX) for r in on_map}
    taken = [_box(*px(r.x, r.y), drawn[id(r)]) for r in on_map]  # robots, then labels
    for r in frame.robots:
        if id(r) not in drawn:  # off the map: hollow, at its edge
            edge = r.radius + 4 / scale
            x = min(max(r.x, vx0 + edge), vx1 - edge)
            y = min(max(r.y, vy0 + edge), vy1 - edge)
            disc(x, y, r.radius, BACKGROUND, outline=COLORS[r.species], least=MIN_ROBOT_PX)
            label = f"{r.serial} at ({r.x:.0f}, {r.y:.0f})"
            lx, ly = px(x, y)
            lx = min(lx + 4, width - draw.textlength(label, font=font) - 2)
            draw.text((lx, ly - 18 if ly > 18 else ly + 6), label, fill=TEXT, font=font)
            continue
        disc(r.x, r.y, r.radius, COLORS[r.species], outline=(0, 0, 0), least=MIN_ROBOT_PX)
        rr = drawn[id(r)]
        cx, cy = px(r.x, r.y)
        heading = (cx + 1.6 * rr * math.cos(r.heading), cy - 1.6 * rr * math.sin(r.heading))
        draw.line((cx, cy, *heading), fill=(0, 0, 0), width=2)
    for r in on_map:
        label = str(r.serial)
        left, top_, right, bottom = draw.textbbox((0, 0), label, font=font)
        spot, leader = _place_label(
            px(r.x, r.y), drawn[id(r)], (right - left, bottom - top_), taken, (width, map_height)
        )
        if leader is not None:
            draw.line(leader, fill=(150, 150, 150), width=1)
        draw.text((spot[0] - left, spot[1] - top_), label, fill=TEXT, font=font)

    image.paste(world_map, (0, 0))
    draw = ImageDraw.Draw(image)
    top = map_height + 3
    draw.line((0, map_height, width, map_height), fill=(180, 180, 180))
    if frame.caption:
        draw.text((4, top), frame.caption, fill=TEXT, font=font)
        top += LEGEND_ROW
    counts = {s: sum(1 for r in frame.robots if r.species == s) for s in (PREY, PREDATOR)}
    draw.text(
        (4, top),
        f"step {frame.step}   prey {counts[PREY]}   predators {counts[PREDATOR]}   "
        f"plants {len(frame.plants)}   poison {len(frame.poison)}   (energy per robot below)",
        fill=TEXT,
        font=font,
    )
    for j, r in enumerate(frame.robots):
        row, column = divmod(j, per_row)
        x, y = 4 + column * LEGEND_COLUMN, top + LEGEND_ROW * (row + 1)
        draw.rectangle((x, y + 3, x + 7, y + 10), fill=COLORS[r.species])
        draw.text((x + 11, y), f"{r.species} {r.serial}: {r.energy:.0f}", fill=TEXT, font=font)
    return image


def _box(cx: float, cy: float, r: float) -> tuple[float, float, float, float]:
    return cx - r, cy - r, cx + r, cy + r


def _overlaps(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _place_label(
    centre: tuple[float, float],
    radius: float,
    size: tuple[float, float],
    taken: list[tuple[float, float, float, float]],
    bounds: tuple[int, int],
) -> tuple[tuple[float, float], tuple[float, float, float, float] | None]:
    """Where a robot's label goes (its top-left corner) and the leader line to draw, if any: the
    first of eight spots around the robot, then eight farther out, that overlaps nothing in
    `taken` and stays on the map; else the first spot. The chosen box joins `taken`."""
    (cx, cy), (w, h) = centre, size
    first = None
    for ring, gap in ((1, 2.0), (2, 2.0 + 1.5 * h)):
        d = radius + gap
        for ux, uy in ((1, -1), (-1, -1), (1, 1), (-1, 1), (1, 0), (-1, 0), (0, -1), (0, 1)):
            x = cx + ux * d - (w if ux < 0 else 0 if ux > 0 else w / 2)
            y = cy + uy * d - (h if uy < 0 else 0 if uy > 0 else h / 2)
            box = (x - LABEL_PAD, y - LABEL_PAD, x + w + LABEL_PAD, y + h + LABEL_PAD)
            first = first or (box, ring)
            inside = x >= 0 and y >= 0 and x + w <= bounds[0] and y + h <= bounds[1]
            if inside and not any(_overlaps(box, other) for other in taken):
                taken.append(box)
                leader = None if ring == 1 else (cx, cy, x + w / 2, y + h / 2)
                return (x, y), leader
    box, ring = first
    taken.append(box)
    return (box[0] + LABEL_PAD, box[1] + LABEL_PAD), None


def render_gif(
    frames: Sequence[Frame],
    path: str | Path,
    *,
    config: FlatlandConfig | None = None,
    view: tuple[float, float, float, float] | None = None,
    max_width: int = 1000,
    fps: float = 25.0,
    misses: bool = False,
) -> Path:
    """Write `frames` as an animated GIF (looping) and return its path. The view defaults to the
    spawn areas widened to every robot recorded; it is scaled to `max_width` pixels wide.
    `misses`: draw the rays that hit nothing too (faint)."""
    if not frames:
        raise ValueError("no frames to render")
    config = config or FlatlandConfig()
    view = view or _view(frames, config, margin=20.0)
    scale = max_width / (view[1] - view[0])
    font = ImageFont.load_default(size=FONT_SIZE)
    # One fixed palette for every frame: quantizing each frame adaptively costs 25x more.
    palette = _palette(config)
    species = _species(frames)
    images = [
        render_frame(f, config, view, scale, font, species, misses).quantize(
            palette=palette, dither=Image.Dither.NONE
        )
        for f in frames
    ]
    path = Path(path)
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=max(20, round(1000 / fps)),
        loop=0,
        optimize=False,
    )
    return path
