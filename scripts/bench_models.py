"""Awkward meshes for the benchmark scripts, written as OBJ with the default cube's textures:
as real models are (open, non-convex, overlapping parts, zero-area triangles at UV poles),
not the convex shapes the fast paths were built for.

Each writer returns (path of the OBJ, triangle count). Run as a script to write them all to a
directory and print their counts.
"""

import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Obj:
    """An OBJ under construction: positions, normals and UVs per corner, faces of 3."""

    def __init__(self):
        self.lines = ["mtllib bricks.mtl", "usemtl bricks"]
        self.materials = {"bricks": (1.0, 1.0, 1.0)}
        self.count = 0
        self.triangles = 0

    def use_material(self, name, kd=(1.0, 1.0, 1.0)):
        """The faces from here on in a material of their own, of colour `kd` and the same maps
        as the others: relief draws each material as a draw of its own; the peer merges them
        into one (and leaves out `kd`)."""
        self.materials[name] = kd
        self.lines.append(f"usemtl {name}")

    def vertex(self, p, n, uv):
        self.lines.append(f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}")
        length = math.sqrt(sum(c * c for c in n)) or 1.0
        self.lines.append(f"vn {n[0] / length:.6f} {n[1] / length:.6f} {n[2] / length:.6f}")
        self.lines.append(f"vt {uv[0]:.6f} {uv[1]:.6f}")
        self.count += 1
        return self.count

    def triangle(self, a, b, c):
        self.lines.append(f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")
        self.triangles += 1

    def grid(self, point, columns, rows, uv_repeat=1.0, skip=lambda r, c: False):
        """A (columns × rows) grid of quads; point(u, v) gives (position, normal)."""
        ids = {}
        for r in range(rows + 1):
            for c in range(columns + 1):
                u, v = c / columns, r / rows
                p, n = point(u, v)
                ids[r, c] = self.vertex(p, n, (u * uv_repeat, v * uv_repeat))
        for r in range(rows):
            for c in range(columns):
                if skip(r, c):
                    continue
                a, b, d, e = ids[r, c], ids[r, c + 1], ids[r + 1, c + 1], ids[r + 1, c]
                self.triangle(a, b, d)
                self.triangle(a, d, e)

    def write(self, directory, name):
        assets = os.path.join(ROOT, "assets")
        with open(os.path.join(directory, "bricks.mtl"), "w") as f:
            for material, kd in self.materials.items():
                f.write(f"newmtl {material}\nKd {kd[0]:.3f} {kd[1]:.3f} {kd[2]:.3f}\n"
                        f"map_Kd {assets}/bricks-albedo.png\n"
                        f"map_Bump {assets}/bricks-normal.png\n")
        path = os.path.join(directory, f"{name}.obj")
        with open(path, "w") as f:
            f.write("\n".join(self.lines) + "\n")
        return path, self.triangles


def sphere_point(centre, radius, u, v, scale=(1, 1, 1)):
    theta, phi = math.pi * v, 2 * math.pi * u
    unit = (math.sin(theta) * math.cos(phi), math.cos(theta), math.sin(theta) * math.sin(phi))
    p = tuple(c + radius * s * x for c, s, x in zip(centre, scale, unit))
    n = tuple(x / s for x, s in zip(unit, scale))
    return p, n


def degenerate_sphere(directory, segments=64, rings=48):
    """A UV sphere as exporters write one: every quad split in two, so each pole quad gives a
    zero-area triangle; UVs repeated 4 times."""
    obj = Obj()
    obj.grid(lambda u, v: sphere_point((0, 0, 0), 1.0, u, v), segments, rings, uv_repeat=4.0)
    return obj.write(directory, "degenerate-sphere")


def open_chest(directory, cells=8):
    """A chest: a box open at the top, its walls seen inside and out, and its lid swung open
    behind it: open, non-convex, 2,304 triangles."""
    obj = Obj()
    w, h, d = 1.6, 1.0, 1.0
    faces = [
        (lambda u, v: ((u - 0.5) * w, v * h, d / 2), (0, 0, 1)),
        (lambda u, v: ((0.5 - u) * w, v * h, -d / 2), (0, 0, -1)),
        (lambda u, v: (w / 2, v * h, (0.5 - u) * d), (1, 0, 0)),
        (lambda u, v: (-w / 2, v * h, (u - 0.5) * d), (-1, 0, 0)),
        (lambda u, v: ((u - 0.5) * w, 0.0, (0.5 - v) * d), (0, -1, 0)),
    ]
    for place, normal in faces:
        obj.grid(lambda u, v, place=place, normal=normal: (place(u, v), normal), cells * 2, cells)
    # The lid: a curved panel hinged at the back edge, opened 110°.
    def lid(u, v):
        angle = math.radians(110)
        arc = (v - 0.5) * math.pi * 0.6
        y0, z0 = h + 0.25 * math.cos(arc) - 0.25 * math.cos(0.3 * math.pi), 0.45 * math.sin(arc) / math.sin(0.3 * math.pi) * d / 2
        # Rotate about the hinge (y = h, z = −d/2) around x.
        dz, dy = z0 + d / 2, y0 - h
        z = -d / 2 + dz * math.cos(angle) - dy * math.sin(angle)
        y = h + dz * math.sin(angle) + dy * math.cos(angle)
        return ((u - 0.5) * w, y, z), (0, math.cos(angle), math.sin(angle))
    obj.grid(lid, cells * 4, cells * 2)
    return obj.write(directory, "open-chest")


def character(directory):
    """A character-like mesh of many overlapping parts, as modellers leave them: a torso, a
    head, arms and legs of open cylinders, hands and feet, all in one mesh: open,
    non-manifold where parts meet, 4,912 triangles."""
    obj = Obj()

    def ellipsoid(centre, radii, segments, rings):
        obj.grid(lambda u, v: sphere_point(centre, 1.0, u, v, radii), segments, rings)

    def limb(start, end, radius, segments=16, rows=10):
        axis = tuple(e - s for s, e in zip(start, end))
        length = math.sqrt(sum(a * a for a in axis))
        a = tuple(x / length for x in axis)
        helper = (1, 0, 0) if abs(a[0]) < 0.9 else (0, 1, 0)
        side = (a[1] * helper[2] - a[2] * helper[1], a[2] * helper[0] - a[0] * helper[2],
                a[0] * helper[1] - a[1] * helper[0])
        s_len = math.sqrt(sum(x * x for x in side))
        side = tuple(x / s_len for x in side)
        other = (a[1] * side[2] - a[2] * side[1], a[2] * side[0] - a[0] * side[2],
                 a[0] * side[1] - a[1] * side[0])

        def point(u, v):
            phi = 2 * math.pi * u
            n = tuple(math.cos(phi) * s + math.sin(phi) * o for s, o in zip(side, other))
            taper = radius * (1.0 - 0.25 * v)
            p = tuple(st + ax * v + taper * x for st, ax, x in zip(start, axis, n))
            return p, n
        obj.grid(point, segments, rows)

    ellipsoid((0, 1.2, 0), (0.38, 0.55, 0.24), 24, 16)
    ellipsoid((0, 2.0, 0), (0.22, 0.26, 0.24), 20, 14)
    for side in (-1, 1):
        limb((side * 0.3, 1.55, 0), (side * 0.85, 0.95, 0.1), 0.09, 16, 10)
        limb((side * 0.85, 0.95, 0.1), (side * 1.0, 0.45, 0.25), 0.075, 16, 10)
        ellipsoid((side * 1.02, 0.38, 0.27), (0.08, 0.11, 0.05), 12, 8)
        limb((side * 0.18, 0.75, 0), (side * 0.22, 0.05, 0.05), 0.13, 16, 12)
        limb((side * 0.22, 0.05, 0.05), (side * 0.24, -0.65, 0.0), 0.1, 16, 12)
        ellipsoid((side * 0.24, -0.72, 0.1), (0.09, 0.06, 0.18), 12, 8)
    return obj.write(directory, "character")


def small_parts(directory, count=400):
    """A scene of many small overlapping parts (one draw; like a kit-bashed prop): `count`
    little open boxes scattered through a volume, 4,000 triangles."""
    import random

    rng = random.Random(7)
    obj = Obj()
    for _ in range(count):
        cx, cy, cz = (rng.uniform(-1, 1) for _ in range(3))
        s = rng.uniform(0.05, 0.15)
        for axis in range(3):
            for sign in (-1, 1):
                if axis == 1 and sign == 1:
                    continue  # open at the top

                def place(u, v, axis=axis, sign=sign):
                    q = [(u - 0.5) * 2 * s, (v - 0.5) * 2 * s]
                    p = [0.0, 0.0, 0.0]
                    p[axis] = sign * s
                    others = [i for i in range(3) if i != axis]
                    p[others[0]], p[others[1]] = q[0], q[1]
                    n = [0, 0, 0]
                    n[axis] = sign
                    return (cx + p[0], cy + p[1], cz + p[2]), n
                obj.grid(place, 1, 1)
    return obj.write(directory, "small-parts")


def many_draws(directory, count=100):
    """A scene of many small draws (a set dressed with props): `count` closed boxes on a
    grid, each in a material of its own colour (one texture atlas, as props often share), so
    relief records `count` draws of 12 triangles where the peer, which merges every material
    and leaves out their colours, records one."""
    obj = Obj()
    side = math.ceil(math.sqrt(count))
    for i in range(count):
        tint = 0.75 + 0.25 * ((i * 37) % 11) / 10
        obj.use_material(f"part{i}", (1.0, tint, 0.5 + tint / 2))
        cx, cz = (i % side) / side * 2 - 1, (i // side) / side * 2 - 1
        s = 0.6 / side
        cy = 0.25 * math.sin(i * 1.7)
        for axis in range(3):
            for sign in (-1, 1):
                def place(u, v, axis=axis, sign=sign):
                    # Corners counter-clockwise seen from outside, so the box is closed and
                    # consistently wound.
                    a, b = [i for i in range(3) if i != axis]
                    q = [(u - 0.5) * 2 * s, (v - 0.5) * 2 * s]
                    if (axis == 1) == (sign > 0):
                        q[0] = -q[0]
                    p = [0.0, 0.0, 0.0]
                    p[axis] = sign * s
                    p[a], p[b] = q[0], q[1]
                    n = [0, 0, 0]
                    n[axis] = sign
                    return (cx + p[0], cy + p[1], cz + p[2]), n
                obj.grid(place, 1, 1)
    return obj.write(directory, "many-draws")


WRITERS = [open_chest, character, degenerate_sphere, small_parts, many_draws]


if __name__ == "__main__":
    directory = sys.argv[1] if len(sys.argv) > 1 else "."
    os.makedirs(directory, exist_ok=True)
    for writer in WRITERS:
        path, triangles = writer(directory)
        print(f"{path}: {triangles} triangles")
