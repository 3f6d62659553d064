"""Matplotlib drawings of the palm paper's diagrams for any configuration.

* `draw_centres`: labelled velocity-centre regions (Fig. 3 for wall + floor, Fig. 5 with a palm
  contact and palm velocity): open polygons, segments/rays and points, each labelled with its
  rotation sign and modes; translations (centres at infinity) are listed in the legend box.
* `draw_force_duals`: the force-dual construction (Fig. 7): each contact's friction-cone dual,
  the part of the signed convex hull with the target's sign, and the negated gravity dual.
* `save_paper_figures`: the paper's box example, written as PNGs (used for docs/images).
The regions are drawn from their exact half-plane representation clipped to the view.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .contact import Box, Contact, Mode, box_in_corner  # noqa: E402
from .force_dual import edge_forces, edge_use, force_duals, signed_hull  # noqa: E402
from .mechanics import ModeRegion, consistent_modes  # noqa: E402
from .reuleaux import CentreRegion  # noqa: E402


def clip_polygon(poly: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman clip of a convex polygon to {x : normals @ x >= offsets}."""
    for a, b in zip(normals, offsets):
        if len(poly) == 0:
            break
        val = poly @ a - b
        out = []
        for k in range(len(poly)):
            p, q, vp, vq = poly[k], poly[(k + 1) % len(poly)], val[k], val[(k + 1) % len(poly)]
            if vp >= 0:
                out.append(p)
            if (vp >= 0) != (vq >= 0):
                out.append(p + (q - p) * vp / (vp - vq))
        poly = np.array(out).reshape(-1, 2)
    return poly


def _halfplanes(region: CentreRegion) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows as centre-plane constraints: a . c >= b (positive rows), a . c = b (zero rows)."""

    def lines(rows: np.ndarray):
        rows = rows.reshape(-1, 3)
        a = region.sign * np.column_stack([-rows[:, 1], rows[:, 0]])
        return a, -region.sign * rows[:, 2]

    pa, pb = lines(region.positive)
    za, zb = lines(region.zero)
    return pa, pb, za, zb


def _label(region: CentreRegion, modes: tuple[Mode, ...]) -> str:
    sign = {1: "+", -1: "-", 0: ""}[region.sign]
    return f"{sign} " + " ".join(m.value for m in modes)


def draw_centres(
    ax,
    contacts: list[Contact],
    found: list[ModeRegion],
    view: tuple[float, float, float, float],
    outline: np.ndarray | None = None,
    title: str = "",
) -> None:
    """Draw the labelled velocity-centre regions of `found` (from consistent_modes)."""
    x0, x1, y0, y1 = view
    box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    colours = {1: "tab:red", -1: "tab:blue"}
    infinity = []
    for m in found:
        for r in m.regions:
            if r.kind != "rotation":
                where = (
                    "rest" if r.kind == "rest" else f"translation {np.round(r.example, 2).tolist()}"
                )
                infinity.append(f"{_label(r, m.modes)} ({where})")
                continue
            pa, pb, za, zb = _halfplanes(r)
            colour = colours[r.sign]
            if r.dim == 2:
                poly = clip_polygon(box, pa, pb)
                if len(poly):
                    ax.fill(poly[:, 0], poly[:, 1], color=colour, alpha=0.12, lw=0)
                    at = poly.mean(axis=0)
                    ax.text(at[0], at[1], _label(r, m.modes), color=colour, fontsize=7, ha="center")
            elif r.dim == 1:
                d = np.array([-za[0][1], za[0][0]]) / np.linalg.norm(za[0])
                base = za[0] * zb[0] / float(za[0] @ za[0])
                span = 4 * max(x1 - x0, y1 - y0)
                t = [-span, span]
                for a, b in list(zip(pa, pb)) + [
                    (np.array([1.0, 0.0]), x0),
                    (np.array([-1.0, 0.0]), -x1),
                    (np.array([0.0, 1.0]), y0),
                    (np.array([0.0, -1.0]), -y1),
                ]:
                    ad, ab = float(a @ d), float(a @ base) - b
                    if abs(ad) < 1e-15:
                        if ab < 0:
                            t = [1, 0]
                        continue
                    bound = -ab / ad
                    t = [max(t[0], bound), t[1]] if ad > 0 else [t[0], min(t[1], bound)]
                if t[0] < t[1]:
                    p, q = base + t[0] * d, base + t[1] * d
                    off = 0.01 * (x1 - x0) * r.sign
                    ax.plot(
                        [p[0] + off * d[1], q[0] + off * d[1]],
                        [p[1] - off * d[0], q[1] - off * d[0]],
                        color=colour,
                        lw=2.5,
                        alpha=0.8,
                    )
                    mid = 0.5 * (p + q)
                    ax.text(
                        mid[0], mid[1], _label(r, m.modes), color=colour, fontsize=7, rotation=0
                    )
            else:
                ax.plot(*r.example, "o", color=colour, ms=6, mfc="none" if r.sign < 0 else colour)
                ax.annotate(
                    _label(r, m.modes),
                    r.example,
                    xytext=(6, 6 * r.sign),
                    textcoords="offset points",
                    color=colour,
                    fontsize=7,
                )
    if outline is not None:
        ring = np.vstack([outline, outline[:1]])
        ax.plot(ring[:, 0], ring[:, 1], "k-", lw=1.5)
    for c in contacts:
        ax.plot(*c.point, "ks", ms=4)
        ax.arrow(
            c.point[0],
            c.point[1],
            0.15 * c.normal[0],
            0.15 * c.normal[1],
            head_width=0.03,
            color="k",
        )
        ends = np.array([c.point - 10 * c.normal, c.point + 10 * c.normal])
        ax.plot(ends[:, 0], ends[:, 1], "k:", lw=0.7)
    ax.axvline(0, color="0.4", lw=3)
    ax.axhline(0, color="0.4", lw=3)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    if infinity:
        ax.text(
            0.01,
            0.01,
            "at infinity / rest:\n" + "\n".join(infinity),
            transform=ax.transAxes,
            fontsize=6,
            va="bottom",
            bbox=dict(fc="white", alpha=0.8),
        )


def draw_force_duals(
    ax,
    contacts: list[Contact],
    modes: tuple[Mode, ...],
    com: np.ndarray,
    origin: np.ndarray,
    view: tuple[float, float, float, float],
    title: str = "",
) -> None:
    """Fig. 7: force duals of the friction cones the modes allow, the hull part with the target's
    sign, and the negated-gravity dual, all about `origin` (not on the target's line)."""
    x0, x1, y0, y1 = view
    forces, points = edge_forces(contacts)
    use = edge_use([modes])
    duals, sign = force_duals(forces, points, origin)
    target, tsign = force_duals(np.array([[0.0, 1.0]]), np.asarray(com)[None], origin)
    box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    cand, valid, support, any_same = signed_hull(duals, sign, int(tsign[0]), use)
    if any_same[0]:
        poly = clip_polygon(box, cand[valid[0]], support[0][valid[0]])
        if len(poly):
            ax.fill(
                poly[:, 0],
                poly[:, 1],
                color="tab:green",
                alpha=0.2,
                lw=0,
                label=f"hull part of sign {'+' if tsign[0] > 0 else '-'}",
            )
    for i, c in enumerate(contacts):
        pair = [k for k in (2 * i, 2 * i + 1) if use[0, k]]
        if len(pair) == 2 and sign[pair[0]] == sign[pair[1]] != 0:
            ax.plot(duals[pair, 0], duals[pair, 1], "-", lw=2, label=f"{c.name or i} cone dual")
        elif len(pair) == 2 and sign[pair[0]] * sign[pair[1]] < 0:
            p, q = duals[pair[0]], duals[pair[1]]
            for a, b in ((p, p - q), (q, q - p)):
                ax.plot([a[0], a[0] + 50 * b[0]], [a[1], a[1] + 50 * b[1]], "-", lw=2)
        for k in pair:
            if sign[k] != 0:
                ax.plot(*duals[k], "o", color="k", mfc="k" if sign[k] > 0 else "white")
                ax.annotate(
                    f"{c.name or i}{'+' if sign[k] > 0 else '-'}",
                    duals[k],
                    xytext=(4, 4),
                    textcoords="offset points",
                    fontsize=7,
                )
    ax.plot(
        *target[0],
        "*",
        ms=12,
        color="tab:orange",
        label=f"-gravity dual ({'+' if tsign[0] > 0 else '-'})",
    )
    ax.axhline(0, color="0.7", lw=0.5)
    ax.axvline(0, color="0.7", lw=0.5)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.legend(fontsize=6, loc="upper right")
    ax.set_title(title, fontsize=9)


def paper_example(mu: float = 0.3, fraction: float = 0.7):
    """The box example used for the docs: a 1 x 1 box leaning at 30 deg, palm under its bottom
    face."""
    cb = box_in_corner(Box(1.0, 1.0), math.radians(30), mu, mu)
    palm = Contact(cb.bottom_face_point(fraction), cb.bottom_face_normal, mu, "palm")
    return cb, [cb.wall, cb.floor, palm]


def save_paper_figures(directory: Path) -> list[Path]:
    """Write fig3_centres.png, fig5_palm_centres.png and fig7_force_duals.png for the example."""
    directory.mkdir(parents=True, exist_ok=True)
    cb, contacts = paper_example()
    view = (-0.8, 2.2, -0.8, 1.8)
    out = []
    fig, ax = plt.subplots(figsize=(7, 6))
    draw_centres(
        ax,
        contacts[:2],
        consistent_modes(contacts[:2]),
        view,
        cb.corners,
        "Fig. 3: velocity centres consistent with wall and floor (+ CCW red, - CW blue)",
    )
    out.append(directory / "fig3_centres.png")
    fig.savefig(out[-1], dpi=130, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 6))
    draw_centres(
        ax,
        contacts,
        [m for m in consistent_modes(contacts, 2, (-1.0, 0.0)) if m.modes[2] is Mode.SR],
        view,
        cb.corners,
        "Fig. 5: with an SR palm contact, palm moving left (wall, floor, palm)",
    )
    out.append(directory / "fig5_palm_centres.png")
    fig.savefig(out[-1], dpi=130, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 6))
    draw_force_duals(
        ax,
        contacts,
        (Mode.ST,) * 3,
        cb.com,
        np.zeros(2),
        (-4.0, 3.0, -4.0, 3.0),
        "Fig. 7: force duals for ST-ST-ST, origin at the corner: stable",
    )
    out.append(directory / "fig7_force_duals.png")
    fig.savefig(out[-1], dpi=130, bbox_inches="tight")
    plt.close(fig)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description="Draw the palm paper's Figs. 3, 5 and 7 for the box example."
    )
    parser.add_argument("directory", type=Path, nargs="?", default=Path("docs/images"))
    for path in save_paper_figures(parser.parse_args().directory):
        print(path)


if __name__ == "__main__":
    main()
