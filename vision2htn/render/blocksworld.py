"""Blocksworld: a 2D side view with a table, lettered blocks and a gripper on a gantry.

The look follows common Blocksworld simulators and is built to be read back from pixels
(``vision2htn.perceive``):

- a **fixed layout** per problem (:class:`BlocksworldLayout`): one stack position (slot) per
  block, in natural order of the block names, marked on the table; a block standing on the table
  always stands on *its own* slot, so a tower stands on the slot of its bottom block and a state
  always looks the same;
- **flat, distinct colours**, a fixed colour per block name (:func:`block_colours`), with a
  dark outline and the block's name written on it;
- a **gripper** hanging from a carriage on a gantry rail.  It travels along the rail at the
  carrying height (above any possible tower), lowers, closes its fingers, lifts; every motion
  is eased (slow start and stop).  A held block hangs between the fingers at the carrying
  height.  When a state is shown still, the gripper waits at the carrying height above the
  slot it last worked on.

Motion is derived from the change of state, not from action names, so the renderer works for
any domain with ``on``/``on-table`` (or ``ontable``) and optionally ``holding``: a block that
goes from a support to the hand is picked up, from the hand to a support put down, from one
support to another (one-arm ``move`` domains) picked up and put down in one motion.

>>> layout = BlocksworldLayout.build(["b", "A", "c"], (640, 400))
>>> layout.names, layout.slot_of("B")
(('A', 'b', 'c'), 1)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from hddl import Domain

from .core import Renderer
from .palette import BGR, distinct_colours, ink_for, rgb
from .state import RenderError, State, Step, World
from .video import ease, frames_for

__all__ = [
    "BACKGROUND",
    "PALETTE",
    "BlocksworldLayout",
    "BlocksworldRenderer",
    "Placement",
    "block_colours",
    "placement",
    "scene_blocks",
]

Image = npt.NDArray[np.uint8]


#: block colours (BGR), flat and far apart in hue; none is close to the background, the table
#: or the gripper
PALETTE: tuple[BGR, ...] = (
    rgb(220, 40, 40),  # red
    rgb(30, 100, 220),  # blue
    rgb(40, 170, 60),  # green
    rgb(245, 205, 20),  # yellow
    rgb(140, 60, 190),  # purple
    rgb(250, 135, 20),  # orange
    rgb(20, 200, 210),  # cyan
    rgb(240, 110, 180),  # pink
    rgb(150, 210, 30),  # lime
    rgb(20, 40, 120),  # navy
    rgb(150, 20, 60),  # maroon
    rgb(0, 120, 110),  # teal
)

BACKGROUND: BGR = rgb(236, 238, 240)
TABLE: BGR = rgb(150, 105, 65)
TABLE_EDGE: BGR = rgb(110, 75, 45)
SLOT_MARK: BGR = rgb(185, 145, 100)
RAIL: BGR = rgb(95, 100, 108)
GRIPPER: BGR = rgb(55, 60, 68)
FINGER: BGR = rgb(85, 90, 100)
OUTLINE: BGR = rgb(35, 35, 35)


def _norm(name: str) -> str:
    return name.casefold().replace("-", "").replace("_", "")


def block_colours(names: Iterable[str]) -> dict[str, BGR]:
    """A fixed colour per block name (keys as given).

    A one-letter name takes the palette colour of its letter (``A`` the first, ``B`` the
    second, …); other names the colour their CRC-32 picks.  Names are taken in natural order
    and a colour already taken moves on to the next free one, so up to ``len(PALETTE)`` blocks
    of a problem always differ; beyond that colours repeat (the letters still differ).

    >>> c = block_colours(["A", "B", "M"])
    >>> c["A"] == PALETTE[0], c["M"] != c["A"]
    (True, True)
    """
    return distinct_colours(names, PALETTE)


# --------------------------------------------------------------------------------------------
# reading the state


@dataclass(frozen=True)
class Placement:
    """Where every block is: ``towers[slot]`` lists the blocks bottom-up on that slot (keys);
    ``held`` is the block in the gripper, if any."""

    towers: tuple[tuple[str, ...], ...]
    held: str | None

    def position(self, block: str) -> tuple[int, int] | None:
        """``(slot, level)`` of a block (level 0 on the table), ``None`` when held."""
        for slot, tower in enumerate(self.towers):
            if block in tower:
                return slot, tower.index(block)
        return None


def _relations(state: State) -> tuple[dict[str, str], set[str], set[str]]:
    on: dict[str, str] = {}
    table: set[str] = set()
    held: set[str] = set()
    for atom in state:
        p = _norm(atom[0])
        if p == "on" and len(atom) == 3:
            on[atom[1]] = atom[2]
        elif p == "ontable" and len(atom) == 2:
            table.add(atom[1])
        elif p == "holding" and len(atom) == 2:
            held.add(atom[1])
    return on, table, held


def placement(state: State, blocks: Sequence[str], world: World | None = None) -> Placement:
    """The :class:`Placement` of ``blocks`` (keys, in slot order) in ``state``."""
    on, table, held = _relations(state)
    spell = world.obj if world is not None else (lambda s: s)
    above: dict[str, str] = {}
    for top, below in on.items():
        if below in above:
            raise RenderError(
                f"blocks {spell(above[below])} and {spell(top)} are both on {spell(below)}"
            )
        above[below] = top
    towers: list[tuple[str, ...]] = []
    placed: set[str] = set()
    for b in blocks:
        tower: list[str] = []
        if b in table:
            cur: str | None = b
            while cur is not None and cur not in placed:
                tower.append(cur)
                placed.add(cur)
                cur = above.get(cur)
        towers.append(tuple(tower))
    if len(held) > 1:
        names = ", ".join(sorted(spell(h) for h in held))
        raise RenderError(f"the gripper holds several blocks: {names}")
    hand = next(iter(held), None)
    missing = [b for b in blocks if b not in placed and b != hand]
    if missing:
        raise RenderError(
            "the state puts no support under "
            + ", ".join(spell(b) for b in missing)
            + " (neither on the table, on a standing block, nor held)"
        )
    return Placement(tuple(towers), hand)


# --------------------------------------------------------------------------------------------
# geometry


def finger_length(block_h: int) -> int:
    """How far the gripper's fingers reach below its head, for blocks ``block_h`` high."""
    return max(6, round(block_h * 0.55))


@dataclass(frozen=True)
class BlocksworldLayout:
    """The fixed geometry of one problem's scene, in pixels (``y`` grows downwards).

    ``blocks`` are the block keys (case-folded) in slot order and ``names`` their spelling;
    block ``i`` of ``blocks`` owns slot ``i``, centred at ``slot_x[i]``.  A block at ``level``
    on slot ``s`` occupies ``block_rect(s, level)``; a held block the rectangle whose top is
    ``carry_top`` under the gripper.
    """

    size: tuple[int, int]
    blocks: tuple[str, ...]
    names: tuple[str, ...]
    slot_x: tuple[int, ...]
    block_w: int
    block_h: int
    #: y of the table's surface (the bottom of level-0 blocks)
    table_y: int
    #: y of the top of the gantry rail
    rail_y: int
    rail_h: int
    #: y of the top of a carried block (above the highest tower that can stand while carrying)
    carry_top: int
    colours: tuple[BGR, ...]

    @classmethod
    def build(cls, names: Iterable[str], size: tuple[int, int]) -> BlocksworldLayout:
        from vision2htn.frames import natural_key

        spelled = sorted({n.casefold(): n for n in names}.values(), key=lambda n: (natural_key(n), n))
        if not spelled:
            raise RenderError("the problem has no blocks to draw")
        w, h = int(size[0]), int(size[1])
        n = len(spelled)
        slots = max(n, 3)
        margin = max(8, w // 16)
        slot_w = (w - 2 * margin) / slots
        table_y = round(h * 0.86)
        rail_y = max(4, round(h * 0.05))
        rail_h = max(4, round(h * 0.022))
        # room between the rail and the table: the gripper travels above the tallest tower
        # (all n blocks, its open fingers clear of the top; carrying, the block clears the
        # n - 1 others), with its head below the rail
        room = table_y - (rail_y + rail_h) - max(10, round(h * 0.06))
        block_h = int(min(slot_w * 0.72, room / (n + 0.95)))
        block_w = int(min(slot_w * 0.78, block_h * 1.25))
        if block_h < 8 or block_w < 8:
            raise RenderError(
                f"{w}x{h} is too small to draw {n} blocks (a block would be "
                f"{block_w}x{block_h} pixels)"
            )
        start = margin + (slots - n) * slot_w / 2
        slot_x = tuple(round(start + (i + 0.5) * slot_w) for i in range(n))
        carry_top = table_y - n * block_h - finger_length(block_h) - round(block_h * 0.15)
        colours = block_colours(spelled)
        return cls(
            size=(w, h),
            blocks=tuple(s.casefold() for s in spelled),
            names=tuple(spelled),
            slot_x=slot_x,
            block_w=block_w,
            block_h=block_h,
            table_y=table_y,
            rail_y=rail_y,
            rail_h=rail_h,
            carry_top=carry_top,
            colours=tuple(colours[s] for s in spelled),
        )

    def slot_of(self, block: str) -> int:
        return self.blocks.index(block.casefold())

    def block_rect(self, slot: int, level: int) -> tuple[int, int, int, int]:
        """``(x0, y0, x1, y1)`` (inclusive-exclusive) of a block standing at ``level`` of
        ``slot``."""
        x0 = self.slot_x[slot] - self.block_w // 2
        y1 = self.table_y - level * self.block_h
        return x0, y1 - self.block_h, x0 + self.block_w, y1

    def top_of(self, slot: int, height: int) -> int:
        """y of the top of a tower of ``height`` blocks on ``slot`` (the table for 0)."""
        return self.table_y - height * self.block_h


def scene_blocks(world: World) -> list[str]:
    """The block keys the renderer draws for ``world``, sorted: objects of a ``block`` type and
    arguments of ``on``/``on-table``/``holding``/``clear`` in the initial state (used by
    ``vision2htn.perceive`` to build the same :class:`BlocksworldLayout`).

    >>> import hddl
    >>> w = World(hddl.Domain("d"), hddl.Problem("p", "d", objects=(hddl.Parameter("B", "block"),)))
    >>> scene_blocks(w)
    ['b']
    """
    found: set[str] = set()
    for k, (_, t) in world.objects.items():
        if _norm(t) in {"block", "blocks"}:
            found.add(k)
    for atom in world.initial_state():
        if _norm(atom[0]) in {"on", "ontable", "holding", "clear"}:
            found.update(atom[1:])
    return sorted(found)


# --------------------------------------------------------------------------------------------
# drawing


@dataclass(frozen=True)
class _Pose:
    """The gripper: centre x, y of its fingers' top (= the top of a grasped block), opening
    (0 closed around a block, 1 open) and the block it carries."""

    x: float
    y: float
    opening: float
    carried: str | None


def _lerp(a: float, b: float, t: float) -> float:
    return a + (b - a) * t


class BlocksworldRenderer(Renderer):
    """Draws Blocksworld problems (see the module documentation for the look)."""

    name = "blocksworld"
    version = 2

    #: seconds per motion phase: travel (plus per screen width), lower/lift (plus per screen
    #: height), grasp/release
    TRAVEL = (0.3, 0.7)
    VERTICAL = (0.3, 0.5)
    GRASP = 0.2

    @classmethod
    def detect(cls, domain: Domain) -> bool:
        preds = {(_norm(p.name), p.arity) for p in domain.predicates}
        return ("on", 2) in preds and ("ontable", 1) in preds

    def __init__(
        self,
        world: World,
        *,
        size: tuple[int, int],
        fps: float,
        seed: int = 0,
        problem_text: str | None = None,
    ) -> None:
        super().__init__(world, size=size, fps=fps, seed=seed, problem_text=problem_text)
        blocks = scene_blocks(world)
        self.layout = BlocksworldLayout.build([world.obj(b) for b in blocks], self.size)
        L = self.layout
        self._background = self._draw_background()
        self._sprites = [self._sprite(i) for i in range(len(L.blocks))]
        self._finger_w = max(3, L.block_w // 10)
        self._finger_len = finger_length(L.block_h)
        self._head_h = max(4, round(L.block_h * 0.22))
        self._spread = max(4, round(L.block_w * 0.22))
        self._pose = _Pose(float(L.slot_x[0]), float(L.carry_top), 1.0, None)

    # ------------------------------------------------------------------------------ set-up

    def _draw_background(self) -> Image:
        L = self.layout
        w, h = L.size
        img = np.empty((h, w, 3), np.uint8)
        img[:] = BACKGROUND
        # table top and its front edge
        cv2.rectangle(img, (0, L.table_y), (w - 1, h - 1), TABLE, -1)
        cv2.rectangle(img, (0, L.table_y), (w - 1, L.table_y + max(2, h // 100)), TABLE_EDGE, -1)
        # stack positions: a light mark under every slot
        mark_h = max(2, round((h - L.table_y) * 0.18))
        y0 = L.table_y + max(4, round((h - L.table_y) * 0.25))
        for x in L.slot_x:
            cv2.rectangle(
                img, (x - L.block_w // 2, y0), (x + L.block_w // 2 - 1, y0 + mark_h), SLOT_MARK, -1
            )
        # gantry: a rail across the top on two posts standing on the table
        post_w = max(3, w // 120)
        rail_x0, rail_x1 = max(2, w // 40), w - 1 - max(2, w // 40)
        cv2.rectangle(img, (rail_x0, L.rail_y), (rail_x1, L.rail_y + L.rail_h), RAIL, -1)
        for px in (rail_x0, rail_x1 - post_w):
            cv2.rectangle(img, (px, L.rail_y), (px + post_w, L.table_y - 1), RAIL, -1)
        return img

    def _sprite(self, i: int) -> Image:
        L = self.layout
        bw, bh = L.block_w, L.block_h
        colour = L.colours[i]
        img = np.empty((bh, bw, 3), np.uint8)
        img[:] = colour
        t = max(1, min(bw, bh) // 18)
        cv2.rectangle(img, (0, 0), (bw - 1, bh - 1), OUTLINE, t)
        text = L.names[i].upper() if len(L.names[i]) <= 3 else L.names[i]
        ink = ink_for(colour)
        font = cv2.FONT_HERSHEY_SIMPLEX
        thick = max(1, bh // 22)
        scale = 1.0
        (tw, th), _ = cv2.getTextSize(text, font, scale, thick)
        scale = min((bh * 0.55) / max(th, 1), (bw * 0.8) / max(tw, 1))
        (tw, th), _ = cv2.getTextSize(text, font, scale, thick)
        org = ((bw - tw) // 2, (bh + th) // 2)
        cv2.putText(img, text, org, font, scale, ink, thick, cv2.LINE_AA)
        return img

    def sprite(self, block: str) -> Image:
        """The image of ``block`` (any case) as drawn: colour, outline and name, ``block_h`` by
        ``block_w`` (``vision2htn.perceive`` tells blocks of one colour apart with it)."""
        return np.array(self._sprites[self.layout.slot_of(block)], dtype=np.uint8)

    # ------------------------------------------------------------------------------ drawing

    def _paste(self, img: Image, sprite: Image, x0: int, y0: int) -> None:
        h, w = sprite.shape[:2]
        H, W = img.shape[:2]
        sx0, sy0 = max(0, -x0), max(0, -y0)
        dx0, dy0 = max(0, x0), max(0, y0)
        dx1, dy1 = min(W, x0 + w), min(H, y0 + h)
        if dx1 > dx0 and dy1 > dy0:
            img[dy0:dy1, dx0:dx1] = sprite[sy0 : sy0 + dy1 - dy0, sx0 : sx0 + dx1 - dx0]

    def _draw(self, place: Placement, pose: _Pose, skip: str | None = None) -> Image:
        """The scene: blocks of ``place`` (without ``skip``, the one moving) and the gripper."""
        L = self.layout
        img = self._background.copy()
        for slot, tower in enumerate(place.towers):
            for level, b in enumerate(tower):
                if b == skip:
                    continue
                x0, y0, _, _ = L.block_rect(slot, level)
                self._paste(img, self._sprites[L.blocks.index(b)], x0, y0)
        self._draw_gripper(img, pose)
        return np.asarray(img, dtype=np.uint8)

    def _draw_gripper(self, img: Image, pose: _Pose) -> None:
        L = self.layout
        x, y = round(pose.x), round(pose.y)
        bw = L.block_w
        fw, fl, hh = self._finger_w, self._finger_len, self._head_h
        gap = round(1 + self._spread * pose.opening)
        # carriage on the rail and the rod down to the head
        cw = max(bw // 2, 12)
        cv2.rectangle(img, (x - cw // 2, L.rail_y - 3), (x + cw // 2, L.rail_y + L.rail_h + 3),
                      GRIPPER, -1)
        rod = max(2, bw // 14)
        cv2.rectangle(img, (x - rod, L.rail_y + L.rail_h), (x + rod, y - hh), GRIPPER, -1)
        # the carried block hangs under the head, between the fingers
        if pose.carried is not None:
            self._paste(img, self._sprites[L.blocks.index(pose.carried)], x - bw // 2, y)
        half = bw // 2 + gap + fw
        cv2.rectangle(img, (x - half, y - hh), (x + half, y - 1), GRIPPER, -1)
        for sign in (-1, 1):
            inner = x + sign * (bw // 2 + gap)
            outer = inner + sign * fw
            x0, x1 = min(inner, outer), max(inner, outer)
            cv2.rectangle(img, (x0, y - hh), (x1, y + fl), FINGER, -1)

    # ------------------------------------------------------------------------------ motion

    def _phase(self, a: _Pose, b: _Pose, seconds: float) -> list[_Pose]:
        n = frames_for(seconds, self.fps)
        out = []
        for k in range(1, n + 1):
            t = ease(k / n)
            # what the gripper carries changes between phases, never within one
            out.append(
                _Pose(_lerp(a.x, b.x, t), _lerp(a.y, b.y, t), _lerp(a.opening, b.opening, t),
                      a.carried)
            )
        return out

    def _travel(self, a: _Pose, b: _Pose) -> list[_Pose]:
        if abs(a.x - b.x) < 0.5 and abs(a.y - b.y) < 0.5:
            return []
        w, h = self.size
        if abs(a.x - b.x) >= 0.5:
            secs = self.TRAVEL[0] + self.TRAVEL[1] * abs(a.x - b.x) / w
        else:
            secs = self.VERTICAL[0] + self.VERTICAL[1] * abs(a.y - b.y) / h
        return self._phase(a, b, secs)

    def _pick(self, pose: _Pose, block: str, slot: int, level: int) -> list[_Pose]:
        """Travel over ``block``, lower, grasp, lift: poses, ending at the carrying height."""
        L = self.layout
        x = float(L.slot_x[slot])
        top = float(L.table_y - (level + 1) * L.block_h)
        over = _Pose(x, float(L.carry_top), 1.0, None)
        poses = self._travel(_Pose(pose.x, pose.y, 1.0, None), over)
        down = _Pose(x, top, 1.0, None)
        poses += self._travel(over, down)
        poses += self._phase(down, _Pose(x, top, 0.0, None), self.GRASP)
        grasped = _Pose(x, top, 0.0, block)
        poses += self._travel(grasped, _Pose(x, float(L.carry_top), 0.0, block))
        return poses

    def _place(self, pose: _Pose, block: str, slot: int, level: int) -> list[_Pose]:
        """Carry ``block`` over ``slot``, lower to ``level``, release, lift."""
        L = self.layout
        x = float(L.slot_x[slot])
        top = float(L.table_y - (level + 1) * L.block_h)
        carrying = _Pose(pose.x, pose.y, 0.0, block)
        over = _Pose(x, float(L.carry_top), 0.0, block)
        poses = self._travel(carrying, over)
        down = _Pose(x, top, 0.0, block)
        poses += self._travel(over, down)
        released = _Pose(x, top, 1.0, None)
        poses += self._phase(_Pose(x, top, 0.0, None), released, self.GRASP)
        poses += self._travel(released, _Pose(x, float(L.carry_top), 1.0, None))
        return poses

    def start(self, state: State) -> Image:
        place = placement(state, self.layout.blocks, self.world)
        if place.held is not None:
            self._pose = _Pose(self._pose.x, self._pose.y, 0.0, place.held)
        return self._draw(place, self._pose)

    def act(self, before: State, step: Step) -> tuple[Iterable[Image], Image]:
        L = self.layout
        p0 = placement(before, L.blocks, self.world)
        p1 = placement(step.state, L.blocks, self.world)
        frames: list[Image] = []
        pose = self._pose
        moved = [b for b in L.blocks if p0.position(b) != p1.position(b) or
                 (p0.held == b) != (p1.held == b)]
        # a block leaving the hand is put down first, then blocks are picked up
        order = sorted(moved, key=lambda b: (p0.held != b, L.blocks.index(b)))
        for b in order:
            src, dst = p0.position(b), p1.position(b)
            if src is not None:
                # scene during the pick: the block's old support, without the block
                scene = Placement(p0.towers, p0.held if p0.held != b else None)
                poses = self._pick(pose, b, *src)
                for q in poses:
                    frames.append(self._draw(scene, q, skip=b if q.carried else None))
                pose = poses[-1] if poses else pose
                p0 = Placement(
                    tuple(tuple(x for x in t if x != b) for t in p0.towers), b
                )
            if dst is not None:
                poses = self._place(_Pose(pose.x, pose.y, 0.0, b), b, *dst)
                scene = Placement(p0.towers, None)
                # lowering and releasing: the block is drawn by the gripper until released
                for q in poses:
                    if q.carried is None:
                        done = Placement(p1.towers, None)
                        frames.append(self._draw(done, q))
                    else:
                        frames.append(self._draw(scene, q))
                pose = poses[-1] if poses else pose
                p0 = Placement(p1.towers, None)
        if p1.held is not None:
            pose = _Pose(pose.x, pose.y, 0.0, p1.held)
        self._pose = pose
        still = self._draw(p1, pose)
        # the last motion frame shows the final pose: it belongs to the still segment
        if frames and np.array_equal(frames[-1], still):
            frames.pop()
        return frames, still
