"""A UV sphere OBJ with the default cube's textures, for the benchmark scripts."""

import math
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def write_sphere(directory, segments=70, rings=70):
    """A UV sphere: 2·segments·(rings−1) triangles (9,660 for 70 × 70)."""
    lines = ["mtllib sphere.mtl", "usemtl bricks"]
    for ring in range(rings + 1):
        theta = math.pi * ring / rings
        for segment in range(segments + 1):
            phi = 2 * math.pi * segment / segments
            x, y, z = math.sin(theta) * math.cos(phi), math.cos(theta), math.sin(theta) * math.sin(phi)
            lines.append(f"v {x:.6f} {y:.6f} {z:.6f}")
            lines.append(f"vn {x:.6f} {y:.6f} {z:.6f}")
            lines.append(f"vt {2 * segment / segments:.6f} {1 - ring / rings:.6f}")
    row = segments + 1
    triangles = 0
    for ring in range(rings):
        for segment in range(segments):
            a = ring * row + segment + 1
            b, c, d = a + row, a + row + 1, a + 1
            if ring != 0:
                lines.append(f"f {a}/{a}/{a} {b}/{b}/{b} {d}/{d}/{d}")
                triangles += 1
            if ring != rings - 1:
                lines.append(f"f {d}/{d}/{d} {b}/{b}/{b} {c}/{c}/{c}")
                triangles += 1
    assets = os.path.join(ROOT, "assets")
    with open(os.path.join(directory, "sphere.obj"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(directory, "sphere.mtl"), "w") as f:
        f.write(
            "newmtl bricks\nKd 1 1 1\n"
            f"map_Kd {assets}/bricks-albedo.png\nmap_Bump {assets}/bricks-normal.png\n"
        )
    return os.path.join(directory, "sphere.obj"), triangles
