"""The side-view renderer: what ``render_mode="rgb_array"`` and ``"human"`` draw, and
``python -m bekker video`` records.

One frame shows, in the rover's side view:

- the terrain profile, filled with each soil's colour (soil patches stand out), with ground ticks
  every 10 cm (labelled every metre) and a texture band that move with the ground, and the rut each
  wheel leaves (drawn as deep as the sinkage it had there);
- the rocker-bogie: the body, the rocker (front axle – rocker pivot – bogie pivot) and the bogie
  (middle axle – bogie pivot – rear axle) with their pivots, the bogie angle, and the wheels with
  spokes and grousers, so that their spin (and slip against the ground) is visible;
- per wheel: the contact's normal force (blue, from the contact) and drawbar pull (orange, from
  the hub along the contact's tangent) as arrows, and the slip as the wheel's colour (green at 0,
  red from 0.5) and a bar above it;
- a heads-up display: time, speed against the commanded speed, distance, energy, each wheel's slip,
  torque and load, and the controller's name when a baseline drives.

Sinkage is a few millimetres, so it is drawn exaggerated (``sinkage_exaggeration``, ×4 by default,
stated on screen): each wheel is drawn that much deeper into its rut. Everything else is to scale.

Drawing uses Pillow (a matplotlib dependency); the human window uses pygame (``pip install
'bekker[human]'``). A 640 × 320 frame takes ≈ 4.5 ms on a 2-core Xeon VM (``python -m bekker
bench`` measures it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

__all__ = ["SOIL_COLOURS", "SideView", "Viewer", "tile"]

#: Fill colour of soil index i (the base soil is 0; patches follow in the order they are listed).
SOIL_COLOURS: tuple[tuple[int, int, int], ...] = (
    (196, 180, 132),  # base: regolith tan
    (132, 104, 78),  # patch 1: dark, loose
    (222, 210, 176),  # patch 2: pale
    (170, 112, 84),  # patch 3: reddish
    (128, 128, 118),  # patch 4: grey
)
#: Fill colour where a rigid obstacle (rock) is the surface: `terrain_profile` reports the soil
#: index ROCK_SURFACE there.
ROCK_COLOUR = (112, 112, 120)
ROCK_SURFACE = 2**32 - 1
SKY = (232, 238, 244)
SURFACE = (92, 80, 60)
LINK = (60, 64, 72)
BODY = (70, 110, 160)
NORMAL_ARROW = (40, 90, 210)
PULL_ARROW = (235, 130, 20)
TEXT = (20, 20, 20)
WHEEL_NAMES = ("front", "middle", "rear")
SPOKES = 6
GROUSERS = 14
#: Arrow length, px, of a third of the side's weight (a wheel's static share).
ARROW_PX = 40.0
#: Drawbar pull is drawn this many times longer than the normal force at the same newtons.
PULL_SCALE = 3.0


class _Source(Protocol):
    """What the renderer reads: the native env's render data and terrain profile."""

    def render_data(self) -> dict[str, Any]: ...
    def terrain_profile(
        self, x0: float, x1: float, n: int
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.uint32]]: ...


def slip_colour(slip: float) -> tuple[int, int, int]:
    """Green at zero slip through yellow (0.25) to red at |slip| ≥ 0.5."""
    u = min(abs(slip) / 0.5, 1.0)
    if u < 0.5:
        return (int(60 + 390 * u), 190, 70)
    return (255, int(190 - 300 * (u - 0.5)), 60)


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu Sans (shipped with matplotlib: it has λ, β, ×) at ``size`` px, else Pillow's
    default font."""
    try:
        import matplotlib

        path = f"{matplotlib.get_data_path()}/fonts/ttf/DejaVuSans.ttf"
        return ImageFont.truetype(path, size)
    except (ImportError, OSError):
        pass
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # an old Pillow without FreeType
        return ImageFont.load_default()


class _Text:
    """Text drawn through a cache of rendered strings (rendering a string costs ≈ 0.2 ms; most
    of a frame's strings repeat from frame to frame)."""

    def __init__(self, font: ImageFont.FreeTypeFont | ImageFont.ImageFont) -> None:
        self.font = font
        self._cache: dict[str, Image.Image] = {}
        box = font.getbbox("Ag")
        self.height = int(box[3]) + 2

    def draw(self, image: Image.Image, xy: tuple[float, float], text: str) -> None:
        mask = self._cache.get(text)
        if mask is None:
            if len(self._cache) > 2048:
                self._cache.clear()
            box = self.font.getbbox(text)
            mask = Image.new("L", (max(1, int(box[2]) + 1), self.height), 0)
            ImageDraw.Draw(mask).text((0, 0), text, fill=255, font=self.font)
            self._cache[text] = mask
        image.paste(TEXT, (int(xy[0]), int(xy[1])), mask)


class SideView:
    """Draws frames of one env and keeps what a frame needs from the past (each wheel's rotation
    angle, integrated from its spin rate, and the ruts).

    Args:
        rover: the scenario's ``rover`` section (its geometry: axle x, pivot heights, body).
        width, height: the frame's size, px.
        view_width_m: the world width the frame spans, m (the scale is ``width / view_width_m``).
        camera: ``"follow"`` (centred on the rover) or ``"fixed"`` (the view of the episode's
            first frame).
        sinkage_exaggeration: how much deeper than the true sinkage the wheels and ruts are
            drawn (≥ 1; stated on screen).
        label: the controller's name, shown in the heads-up display.
    """

    def __init__(
        self,
        rover: Mapping[str, Any],
        *,
        width: int = 640,
        height: int = 320,
        view_width_m: float = 2.4,
        camera: str = "follow",
        sinkage_exaggeration: float = 4.0,
        label: str = "",
    ) -> None:
        from bekker.errors import InputError

        for name, value, low in (("width", width, 64), ("height", height, 48)):
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= 8192:
                raise InputError(
                    f"render {name} must be an integer in [{low}, 8192], got {value!r}"
                )
        if camera not in ("follow", "fixed"):
            raise InputError(f"camera must be 'follow' or 'fixed', got {camera!r}")
        if not (isinstance(view_width_m, (int, float)) and 0.2 <= view_width_m <= 1000):
            raise InputError(f"view_width_m must be in [0.2, 1000] m, got {view_width_m!r}")
        if not (isinstance(sinkage_exaggeration, (int, float)) and 1 <= sinkage_exaggeration <= 50):
            raise InputError(
                f"sinkage_exaggeration must be in [1, 50], got {sinkage_exaggeration!r}"
            )
        self.width, self.height = width, height
        self.scale = width / float(view_width_m)  # px per metre
        self.camera = camera
        self.exaggeration = float(sinkage_exaggeration)
        self.label = label
        r = rover["wheel"]["radius_m"]
        h = rover["rocker_pivot_height_m"]
        bogie_x = 0.5 * (rover["middle_axle_x_m"] + rover["rear_axle_x_m"])
        #: Points in the rocker frame (origin at the rocker pivot): bogie pivot, body corners.
        self._bogie_pivot_b = (bogie_x, rover["bogie_pivot_height_m"] - h)
        span = rover["front_axle_x_m"] - rover["rear_axle_x_m"]
        bx, bz = rover["body_com_x_m"], rover["body_com_height_m"] - h
        half_w, half_h = 0.3 * span, 0.045
        self._body_centre_b = (bx, bz)
        self._body_b = [
            (bx - half_w, bz - half_h),
            (bx + half_w, bz - half_h),
            (bx + half_w, bz + half_h),
            (bx - half_w, bz + half_h),
        ]
        self.radius_m = float(r)
        self._font = _Text(_font(max(9, height // 26)))
        self._small = _Text(_font(max(8, height // 32)))
        # Noise of the texture band (fixed: it moves with the ground, not the camera).
        self._texture = np.random.default_rng(7).integers(-18, 19, (24, 512)).astype(np.int16)
        self._sky = np.empty((height, width, 3), dtype=np.uint8)
        self._sky[:] = SKY
        self.centre = (0.0, 0.0)
        self.reset()

    def reset(self) -> None:
        """Forgets the episode: wheel angles, ruts, the fixed camera's view."""
        self.wheel_angles = np.zeros(3)
        self._rut_x = np.zeros(0)
        self._rut_z = np.zeros(0)
        self._rut_buf_x: list[float] = []
        self._rut_buf_z: list[float] = []
        self._fixed: tuple[float, float] | None = None

    def observe(self, data: Mapping[str, Any], dt_s: float) -> None:
        """Advances the history by one env step of ``dt_s`` seconds ending in ``data`` (the
        wheels turn by their absolute spin rate; a wheel in contact adds to its rut)."""
        spins = np.asarray(data["absolute_spin_rate_rad_s"], dtype=np.float64)
        # Wrapped into [−π, π): continuous through 0, where a wheel at rest sits.
        turned = self.wheel_angles + spins * dt_s
        self.wheel_angles = (turned + math.pi) % (2.0 * math.pi) - math.pi
        for i in range(3):
            if data["contacts"][i] > 0:
                ax = data["axles"][i][0]
                a = data["contact_angle_rad"][i]
                self._rut_buf_x.append(ax - self.radius_m * math.sin(a))
                self._rut_buf_z.append(data["sinkage_m"][i])
        if len(self._rut_buf_x) > 256:
            self._flush_ruts()

    def _flush_ruts(self) -> None:
        if self._rut_buf_x:
            self._rut_x = np.concatenate([self._rut_x, self._rut_buf_x])[-60_000:]
            self._rut_z = np.concatenate([self._rut_z, self._rut_buf_z])[-60_000:]
            self._rut_buf_x, self._rut_buf_z = [], []

    # --- geometry ---

    def to_pixels(self, x: float, z: float) -> tuple[float, float]:
        """Where the world point (x, z), m, is drawn in the last frame: (column, row), px."""
        cx, cz = self.centre
        return ((x - cx) * self.scale + 0.5 * self.width, 0.5 * self.height - (z - cz) * self.scale)

    def _view(self, data: Mapping[str, Any], source: _Source) -> tuple[float, float]:
        """The world point at the frame's centre."""
        if self.camera == "fixed" and self._fixed is not None:
            return self._fixed
        px, _ = data["pivot"]
        heights, _ = source.terrain_profile(px - 0.01, px + 0.01, 2)
        centre = (px + 0.1, float(heights.mean()) + 0.2 * self.height / self.scale)
        if self.camera == "fixed":
            centre = (px + 0.25 * self.width / self.scale, centre[1])
            self._fixed = centre
        return centre

    def frame(self, data: Mapping[str, Any], source: _Source) -> npt.NDArray[np.uint8]:
        """The frame (height × width × 3, uint8) of the env's current ``data``."""
        w, h, s = self.width, self.height, self.scale
        cx, cz = self._view(data, source)
        self.centre = (cx, cz)
        x0 = cx - 0.5 * w / s
        x1 = cx + 0.5 * (w - 1) / s
        heights, soils = source.terrain_profile(x0, x1, w)
        self._flush_ruts()

        def col(x: float) -> float:
            return (x - cx) * s + 0.5 * w

        def row(z: float) -> float:
            return 0.5 * h - (z - cz) * s

        # Ground: soil colour below the surface, the texture band, then the ruts.
        ground = np.clip(np.round(0.5 * h - (heights - cz) * s), 0, h).astype(np.int64)
        palette = np.asarray(SOIL_COLOURS, dtype=np.uint8)
        fill = palette[np.minimum(soils, len(palette) - 1)]
        fill[soils == ROCK_SURFACE] = ROCK_COLOUR
        img = self._sky.copy()
        first_row = int(ground.min())  # rows above the highest ground are all sky
        if first_row < h:
            below = np.arange(first_row, h)[:, None] >= ground[None, :]
            np.copyto(img[first_row:], fill[None, :, :], where=below[:, :, None])
        band = self._texture.shape[0]
        cols = np.arange(w)
        tex_cols = np.floor(np.linspace(x0, x1, w) * s).astype(np.int64) % self._texture.shape[1]
        band_rows = ground[None, :] + 2 + np.arange(band)[:, None]
        ok = (band_rows >= 0) & (band_rows < h)
        r_idx, c_idx = band_rows[ok], np.broadcast_to(cols, band_rows.shape)[ok]
        shade = self._texture[:, tex_cols][ok]
        img[r_idx, c_idx] = np.clip(img[r_idx, c_idx] + shade[:, None], 0, 255).astype(np.uint8)
        if self._rut_x.size:
            in_view = (self._rut_x >= x0) & (self._rut_x <= x1)
            if in_view.any():
                rc = np.round((self._rut_x[in_view] - cx) * s + 0.5 * w).astype(np.int64)
                rut_px = np.zeros(w)
                np.maximum.at(
                    rut_px, np.clip(rc, 0, w - 1), self._rut_z[in_view] * self.exaggeration * s
                )
                depth = np.ceil(rut_px).astype(np.int64)
                deepest = int(depth.max())
                if deepest > 0:
                    rows = ground[None, :] + np.arange(deepest)[:, None]
                    hit = (np.arange(deepest)[:, None] < depth[None, :]) & (rows >= 0) & (rows < h)
                    rr, cc = rows[hit], np.broadcast_to(cols, rows.shape)[hit]
                    img[rr, cc] = (img[rr, cc] * 0.55).astype(np.uint8)

        image = Image.fromarray(img)
        draw = ImageDraw.Draw(image)
        # The surface line and the ground ticks (every 10 cm, labelled every metre).
        surface = [(float(c), float(g)) for c, g in zip(range(w), ground, strict=True)]
        draw.line(surface, fill=SURFACE, width=2)
        first = math.ceil(x0 * 10.0)
        for k in range(first, math.floor(x1 * 10.0) + 1):
            x = k / 10.0
            tc = round(col(x))
            if not 0 <= tc < w:
                continue
            g = int(ground[tc])
            major = k % 10 == 0
            draw.line([(tc, g), (tc, g + (12 if major else 5))], fill=SURFACE, width=1)
            if major:
                self._small.draw(image, (tc + 2, g + 12), f"{k // 10} m")

        # The rover: drawn wheel centres sit deeper by the exaggerated extra sinkage.
        px, pz = data["pivot"]
        th, be = data["pitch_rad"], data["bogie_rad"]
        extra = [(self.exaggeration - 1.0) * z for z in data["sinkage_m"]]
        centres = [(a[0], a[1] - e) for a, e in zip(data["axles"], extra, strict=True)]

        def rocker_point(p: tuple[float, float]) -> tuple[float, float]:
            c, sn = math.cos(th), math.sin(th)
            return (px + c * p[0] - sn * p[1], pz + sn * p[0] + c * p[1])

        bogie = rocker_point(self._bogie_pivot_b)
        body = [rocker_point(p) for p in self._body_b]

        def to_px(p: tuple[float, float]) -> tuple[float, float]:
            return (col(p[0]), row(p[1]))

        lw = max(3, int(0.012 * s))
        body_centre = rocker_point(self._body_centre_b)
        draw.line([to_px((px, pz)), to_px(body_centre)], fill=LINK, width=lw)
        draw.polygon([to_px(p) for p in body], fill=BODY, outline=LINK)
        draw.line([to_px(centres[0]), to_px((px, pz)), to_px(bogie)], fill=LINK, width=lw)
        draw.line([to_px(centres[1]), to_px(bogie), to_px(centres[2])], fill=LINK, width=lw)
        rp = max(3, int(0.012 * s))
        for pivot in ((px, pz), bogie):
            c, r_ = to_px(pivot)
            draw.ellipse([c - rp, r_ - rp, c + rp, r_ + rp], fill=(245, 245, 245), outline=LINK)
        bc, br = to_px(bogie)
        self._small.draw(image, (bc + rp + 2, br - 2 * rp - 4), f"β {math.degrees(be):+.1f}°")

        radius_px = self.radius_m * s
        load_ref = max(data["weight_n"] / 3.0, 1e-9)
        for i in range(3):
            c, r_ = to_px(centres[i])
            slip = data["slip"][i]
            draw.ellipse(
                [c - radius_px, r_ - radius_px, c + radius_px, r_ + radius_px],
                fill=slip_colour(slip),
                outline=(30, 30, 30),
                width=2,
            )
            phi = -self.wheel_angles[i]  # forward spin turns the wheel clockwise on screen
            for k in range(GROUSERS):
                a = phi + 2.0 * math.pi * k / GROUSERS
                ca, sa = math.cos(a), math.sin(a)
                draw.line(
                    [
                        (c + radius_px * ca, r_ - radius_px * sa),
                        (c + 1.12 * radius_px * ca, r_ - 1.12 * radius_px * sa),
                    ],
                    fill=(30, 30, 30),
                    width=2,
                )
            for k in range(SPOKES):
                a = phi + 2.0 * math.pi * k / SPOKES
                draw.line(
                    [(c, r_), (c + radius_px * math.cos(a), r_ - radius_px * math.sin(a))],
                    fill=(40, 40, 40),
                    width=2 if k else 4,  # one spoke thicker: the turn reads at a glance
                )
            hub = max(2.0, 0.15 * radius_px)
            draw.ellipse([c - hub, r_ - hub, c + hub, r_ + hub], fill=(40, 40, 40))
            # Forces at the contact, along its normal and tangent.
            if data["contacts"][i] > 0:
                a = data["contact_angle_rad"][i]
                n = (-math.sin(a), math.cos(a))
                t = (math.cos(a), math.sin(a))
                cp = (c - radius_px * n[0], r_ + radius_px * n[1])
                ln = ARROW_PX * data["normal_load_n"][i] / load_ref
                lp = ARROW_PX * PULL_SCALE * data["drawbar_pull_n"][i] / load_ref
                _arrow(draw, cp, (cp[0] + ln * n[0], cp[1] - ln * n[1]), NORMAL_ARROW)
                # The pull acts at the axle along the contact's tangent: drawn from the hub.
                _arrow(draw, (c, r_), (c + lp * t[0], r_ - lp * t[1]), PULL_ARROW)
            # The slip bar above the wheel.
            top = r_ - 1.2 * radius_px - 6
            bar = 40.0 * min(abs(slip), 1.0)
            draw.rectangle([c - 4, top - bar, c + 4, top], fill=slip_colour(slip), outline=TEXT)
            self._small.draw(image, (c + 7, top - 12), f"λ {slip:+.2f}")

        self._hud(image, data)
        return np.asarray(image)

    def _hud(self, image: Image.Image, data: Mapping[str, Any]) -> None:
        v, vc = data["speed_m_s"] * 3600.0, data["commanded_speed_m_s"] * 3600.0
        top = (
            f"t {data['time_s']:6.1f} s   v {v:4.0f} m/h (cmd {vc:.0f})   "
            f"x {data['distance_m']:5.2f} m   E+ {data['energy_j']:6.1f} J"
        )
        if self.label:
            top += f"   [{self.label}]"
        if data["end_reason"] != "running":
            top += f"   {data['end_reason']}"
        if self.width >= 560:
            wheels = "   ".join(
                f"{name[0].upper()}: λ {data['slip'][i]:+.2f} T {data['motor_torque_nm'][i]:+.2f} "
                f"N·m N {data['normal_load_n'][i]:.0f} N"
                for i, name in enumerate(WHEEL_NAMES)
            )
        else:  # a small tile: slips and torques only
            wheels = "λ " + " ".join(f"{x:+.2f}" for x in data["slip"])
            wheels += "   T " + " ".join(f"{x:+.1f}" for x in data["motor_torque_nm"])
        self._font.draw(image, (6, 4), top)
        self._small.draw(image, (6, 6 + self._font.height), wheels)
        legend = f"sinkage ×{self.exaggeration:g}"
        if self.width >= 560:
            legend += (
                f"   arrows: normal force (blue), drawbar pull ×{PULL_SCALE:g} (orange); "
                f"{ARROW_PX:.0f} px = W/3"
            )
        self._small.draw(image, (6, self.height - 4 - self._small.height), legend)


def _arrow(
    draw: ImageDraw.ImageDraw,
    start: tuple[float, float],
    end: tuple[float, float],
    colour: tuple[int, int, int],
) -> None:
    dx, dy = end[0] - start[0], end[1] - start[1]
    length = math.hypot(dx, dy)
    if length < 2.0:
        return
    draw.line([start, end], fill=colour, width=3)
    ux, uy = dx / length, dy / length
    head = min(8.0, 0.5 * length)
    left = (end[0] - head * (ux - 0.5 * uy), end[1] - head * (uy + 0.5 * ux))
    right = (end[0] - head * (ux + 0.5 * uy), end[1] - head * (uy - 0.5 * ux))
    draw.polygon([end, left, right], fill=colour)


def tile(frames: Sequence[npt.NDArray[np.uint8]], columns: int) -> npt.NDArray[np.uint8]:
    """Frames of equal size in a grid of ``columns`` columns (a thin white line between tiles)."""
    rows = -(-len(frames) // columns)
    h, w, _ = frames[0].shape
    out = np.full((rows * h + rows - 1, columns * w + columns - 1, 3), 255, dtype=np.uint8)
    for k, f in enumerate(frames):
        r, c = divmod(k, columns)
        out[r * (h + 1) : r * (h + 1) + h, c * (w + 1) : c * (w + 1) + w] = f
    return out


class Viewer:
    """An env's rendering: its :class:`SideView` (one per tiled sub-env for a vector env), the
    episode each view follows, and the pygame window of ``human`` mode.

    Args:
        rover: the scenario's ``rover`` section.
        mode: ``"rgb_array"`` or ``"human"``.
        width, height: the frame's size, px (a vector env's whole grid).
        options: :class:`SideView` options (``view_width_m``, ``camera``,
            ``sinkage_exaggeration``) and, for a vector env, ``tiles`` (how many sub-envs, default
            up to 16) and ``columns``.
        fps: frames per second of the human window.
        tiles: sub-envs drawn (1 for a single env).
    """

    def __init__(
        self,
        rover: Mapping[str, Any],
        mode: str,
        width: int,
        height: int,
        options: Mapping[str, Any] | None,
        fps: float,
        tiles: int = 1,
    ) -> None:
        from bekker.errors import InputError

        opts = dict(options or {})
        count = int(opts.pop("tiles", tiles))
        columns = int(opts.pop("columns", math.ceil(math.sqrt(count))))
        unknown = set(opts) - {"view_width_m", "camera", "sinkage_exaggeration"}
        if unknown:
            raise InputError(
                f"unknown render options {sorted(unknown)}; supported: view_width_m, camera, "
                "sinkage_exaggeration (and tiles, columns for a vector env)"
            )
        if not 1 <= count <= tiles or not 1 <= columns <= count:
            raise InputError(
                f"render tiles must be in [1, {tiles}] and columns in [1, tiles], got "
                f"{count} and {columns}"
            )
        rows = -(-count // columns)
        tile_w, tile_h = (width - columns + 1) // columns, (height - rows + 1) // rows
        if tiles > 1:
            opts.setdefault("view_width_m", 2.4)
        self.views = [SideView(rover, width=tile_w, height=tile_h, **opts) for _ in range(count)]
        self.columns = columns
        self.size = (height, width)
        self.mode = mode
        self.fps = fps
        self._episodes = [-1] * count
        self._window: Any = None
        if mode == "human":
            try:
                import pygame  # noqa: F401
            except ImportError:
                raise InputError(
                    "render_mode='human' needs pygame: pip install 'bekker[human]'"
                ) from None

    def restart(self, k: int | None = None) -> None:
        """View ``k`` (every view if None) starts afresh at the next observation (after a
        restored state: its history no longer applies)."""
        for i in range(len(self.views)) if k is None else [k]:
            self._episodes[i] = -1

    def observe(self, data: Mapping[str, Any], dt_s: float, k: int = 0) -> None:
        """View ``k`` sees the env's data after a reset or a step of ``dt_s``."""
        if data["episode_index"] != self._episodes[k]:
            self.views[k].reset()
            self._episodes[k] = data["episode_index"]
        else:
            self.views[k].observe(data, dt_s)

    def frame(self, sources: Sequence[_Source], label: str = "") -> npt.NDArray[np.uint8]:
        """The frame of each view's source (tiled for several)."""
        frames = []
        for view, source in zip(self.views, sources, strict=True):
            view.label = label
            frames.append(view.frame(source.render_data(), source))
        if len(frames) == 1:
            return frames[0]
        grid = tile(frames, self.columns)
        out = np.full((*self.size, 3), 255, dtype=np.uint8)
        out[: grid.shape[0], : grid.shape[1]] = grid
        return out

    def show(self, frame: npt.NDArray[np.uint8], title: str) -> None:
        """Shows a frame in the human window (opened at the first call), at ``fps``."""
        try:
            import pygame
        except ImportError:
            from bekker.errors import InputError

            raise InputError(
                "render_mode='human' needs pygame: pip install 'bekker[human]'"
            ) from None
        if self._window is None:
            pygame.init()
            pygame.display.init()
            self._window = pygame.display.set_mode((frame.shape[1], frame.shape[0]))
            pygame.display.set_caption(title)
            self._clock = pygame.time.Clock()
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        self._window.blit(surface, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        """Closes the human window, if open."""
        if self._window is not None:
            import pygame

            pygame.display.quit()
            pygame.quit()
            self._window = None
