#!/usr/bin/env python3
"""Writes difftop's generated assets (standard library only, deterministic output):

  assets/meshes/t_block.obj        Push-T block: a top bar and a stem (two boxes), origin at the centroid
  assets/meshes/mug.obj            non-convex mug: hollow cylinder with a bottom and a C-shaped handle
  assets/meshes/drawer_handle.obj  U-shaped pull handle: two posts and a grip bar (three boxes)
  assets/textures/checker.png      64x64 grey checker (8x8 tiles) for the table
  assets/textures/uv_quadrants.png 8x8: red top-left, green top-right, blue bottom-left, white bottom-right

Run from anywhere: python3 scripts/make_meshes.py. Units are metres. Faces are counter-clockwise seen
from outside; OBJ texture coordinates have v pointing up (v = 0 is the bottom row of the image).
"""

import math
import os
import struct
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def fmt(x):
    """Fixed 9-decimal text without negative zero."""
    s = "%.9f" % x
    return "0.000000000" if s == "-0.000000000" else s


class Obj:
    def __init__(self):
        self.v, self.vt, self.vn, self.f = [], [], [], []

    def vertex(self, p, n, uv):
        self.v.append(p)
        self.vn.append(n)
        self.vt.append(uv)
        return len(self.v)  # OBJ indices are 1-based

    def tri(self, a, b, c):
        """Adds a triangle, ordered so that it is counter-clockwise seen from the side its vertex normals
        point to (the outside)."""
        pa, pb, pc = (self.v[i - 1] for i in (a, b, c))
        e1 = [pb[k] - pa[k] for k in range(3)]
        e2 = [pc[k] - pa[k] for k in range(3)]
        cross = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0])
        n = [sum(self.vn[i - 1][k] for i in (a, b, c)) for k in range(3)]
        self.f.append((a, b, c) if sum(cross[k] * n[k] for k in range(3)) > 0.0 else (a, c, b))

    def write(self, path, header):
        lines = ["# " + h if h else "#" for h in header]
        lines += ["v %s %s %s" % tuple(fmt(c) for c in p) for p in self.v]
        lines += ["vt %s %s" % tuple(fmt(c) for c in uv) for uv in self.vt]
        lines += ["vn %s %s %s" % tuple(fmt(c) for c in n) for n in self.vn]
        lines += ["f " + " ".join("%d/%d/%d" % (i, i, i) for i in face) for face in self.f]
        with open(path, "w", newline="\n") as out:
            out.write("\n".join(lines) + "\n")


def add_box(obj, centre, half):
    """Axis-aligned box, flat normals, 4 vertices and 2 triangles per face, UVs [0,1]^2 per face."""
    cx, cy, cz = centre
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = [0.0, 0.0, 0.0]
            n[axis] = sign
            # Tangent directions u, v with u x v = n: (0,0),(1,0),(1,1),(0,1) runs counter-clockwise.
            u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3
            if sign < 0:
                u_axis, v_axis = v_axis, u_axis
            ids = []
            for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = [cx, cy, cz]
                p[axis] += sign * half[axis]
                p[u_axis] += su * half[u_axis]
                p[v_axis] += sv * half[v_axis]
                ids.append(obj.vertex(p, n, (0.5 * (su + 1), 0.5 * (sv + 1))))
            obj.tri(ids[0], ids[1], ids[2])
            obj.tri(ids[0], ids[2], ids[3])


def add_lathe(obj, strips, segments):
    """Surface of revolution about z. Each strip is a list of (r, z, n_r, n_z) rows; consecutive rows of a
    strip are joined by a band of quads; rows at r = 0 (poles) get triangles. UVs: (angle / 2 pi, z)."""
    for strip in strips:
        rows = []
        for (r, z, nr, nz) in strip:
            row = []
            for j in range(segments + 1):
                phi = 2.0 * math.pi * (j % segments) / segments
                c, s = math.cos(phi), math.sin(phi)
                row.append(obj.vertex((r * c, r * s, z), (nr * c, nr * s, nz), (j / segments, z)))
            rows.append(row)
        for i in range(len(strip) - 1):
            r0, r1 = strip[i][0], strip[i + 1][0]
            for j in range(segments):
                a, b, c, d = rows[i][j], rows[i + 1][j], rows[i + 1][j + 1], rows[i][j + 1]
                if r1 > 0.0:
                    obj.tri(a, b, c)
                if r0 > 0.0:
                    obj.tri(a, c, d)


def add_c_handle(obj, centre_x, centre_z, major, minor, arcs, rings):
    """Half torus in the xz-plane, bulging to +x: tube centre c(t) = (centre_x + major cos t, 0,
    centre_z + major sin t), t in [-90 deg, 90 deg], closed by flat discs at both ends."""
    rows = []
    for i in range(arcs + 1):
        t = -0.5 * math.pi + math.pi * i / arcs
        ct, st = math.cos(t), math.sin(t)
        row = []
        for j in range(rings + 1):
            a = 2.0 * math.pi * (j % rings) / rings
            # Tube frame: radial e_r = (ct, 0, st), binormal e_y = (0, 1, 0).
            n = (math.cos(a) * ct, math.sin(a), math.cos(a) * st)
            p = (centre_x + major * ct + minor * n[0], minor * n[1], centre_z + major * st + minor * n[2])
            row.append(obj.vertex(p, n, (i / arcs, j / rings)))
        rows.append(row)
    for i in range(arcs):
        for j in range(rings):
            a, b, c, d = rows[i][j], rows[i + 1][j], rows[i + 1][j + 1], rows[i][j + 1]
            obj.tri(a, b, c)
            obj.tri(a, c, d)
    # End discs in the plane x = centre_x. The tube leaves its first end along +x and reaches its last
    # end along -x, so both discs face -x (into the mug wall).
    for t in (-0.5 * math.pi, 0.5 * math.pi):
        cz = centre_z + major * math.sin(t)
        centre = obj.vertex((centre_x, 0.0, cz), (-1.0, 0.0, 0.0), (0.5, 0.5))
        ring = []
        for j in range(rings):
            a = 2.0 * math.pi * j / rings
            p = (centre_x, minor * math.sin(a), cz + minor * math.cos(a) * math.sin(t))
            ring.append(obj.vertex(p, (-1.0, 0.0, 0.0), (0.5 + 0.5 * math.cos(a), 0.5 + 0.5 * math.sin(a))))
        for j in range(rings):
            obj.tri(centre, ring[j], ring[(j + 1) % rings])


def t_block():
    bar = (0.100, 0.025, 0.030)   # x, y, z sizes
    stem = (0.025, 0.075, 0.030)
    # Before shifting: the stem spans y in [-0.075, 0], the bar y in [0, 0.025].
    a_bar, a_stem = bar[0] * bar[1], stem[0] * stem[1]
    y_bar, y_stem = 0.5 * bar[1], -0.5 * stem[1]
    y_centroid = (a_bar * y_bar + a_stem * y_stem) / (a_bar + a_stem)  # = -1/112 m
    bar_c = (0.0, y_bar - y_centroid, 0.0)
    stem_c = (0.0, y_stem - y_centroid, 0.0)
    obj = Obj()
    add_box(obj, bar_c, tuple(0.5 * s for s in bar))
    add_box(obj, stem_c, tuple(0.5 * s for s in stem))
    header = [
        "difftop Push-T block, generated by scripts/make_meshes.py (do not edit by hand). Metres.",
        "A T made of two boxes, 0.03 high; the top bar runs along x, the stem points along -y.",
        "  bar : size 0.100 x 0.025 x 0.030, centre (0, %s, 0) = (0, 3/140, 0)" % fmt(bar_c[1]),
        "  stem: size 0.025 x 0.075 x 0.030, centre (0, %s, 0) = (0, -1/35, 0)" % fmt(stem_c[1]),
        "Origin: the centroid (centre of mass for uniform density), which lies on the stem axis 1/112 m",
        "below the bar/stem junction; z = 0 is mid-height (resting on a table top at z = 0, the origin",
        "is at z = 0.015).",
        "A matching Bullet btCompoundShape has these two btBoxShape children (half extents",
        "(0.05, 0.0125, 0.015) and (0.0125, 0.0375, 0.015)) at the centres above.",
        "Volume 1.3125e-4 m^3; faces counter-clockwise seen from outside; flat normals.",
    ]
    obj.write(os.path.join(ROOT, "assets", "meshes", "t_block.obj"), header)


def mug():
    r_out, r_in, height, bottom = 0.040, 0.036, 0.090, 0.008
    obj = Obj()
    strips = [
        [(0.0, 0.0, 0.0, -1.0), (r_out, 0.0, 0.0, -1.0)],                 # outer bottom disc
        [(r_out, 0.0, 1.0, 0.0), (r_out, height, 1.0, 0.0)],              # outer wall
        [(r_out, height, 0.0, 1.0), (r_in, height, 0.0, 1.0)],            # rim
        [(r_in, height, -1.0, 0.0), (r_in, bottom, -1.0, 0.0)],           # inner wall
        [(r_in, bottom, 0.0, 1.0), (0.0, bottom, 0.0, 1.0)],              # inner bottom
    ]
    add_lathe(obj, strips, segments=48)
    add_c_handle(obj, centre_x=r_out - 0.002, centre_z=0.5 * height, major=0.025, minor=0.006, arcs=24,
                 rings=12)
    header = [
        "difftop mug, generated by scripts/make_meshes.py (do not edit by hand). Metres.",
        "A non-convex test object: a hollow cylinder about z (outer radius 0.040, inner radius 0.036,",
        "height 0.090, bottom 0.008 thick, 48 segments) with a C-shaped handle on the +x side (half torus",
        "in the xz-plane, major radius 0.025 about (0.038, 0, 0.045), tube radius 0.006; its ends sit in the",
        "wall). Origin: centre of the outer bottom face; z up. The handle overlaps the wall (the mesh is",
        "not a single watertight surface there). Faces counter-clockwise seen from outside.",
    ]
    obj.write(os.path.join(ROOT, "assets", "meshes", "mug.obj"), header)


def drawer_handle():
    obj = Obj()
    post_half = (0.015, 0.006, 0.006)
    add_box(obj, (0.015, -0.045, 0.0), post_half)
    add_box(obj, (0.015, 0.045, 0.0), post_half)
    add_box(obj, (0.036, 0.0, 0.0), (0.006, 0.057, 0.006))
    header = [
        "difftop drawer handle, generated by scripts/make_meshes.py (do not edit by hand). Metres.",
        "A U-shaped pull made of three boxes. Origin: centre of the mounting footprint on the drawer",
        "front, which is the plane x = 0; the handle sticks out along +x and runs along y.",
        "  posts: size 0.030 x 0.012 x 0.012, centres (0.015, -0.045, 0) and (0.015, 0.045, 0)",
        "  grip : size 0.012 x 0.114 x 0.012, centre (0.036, 0, 0)  (x in [0.030, 0.042])",
        "Faces counter-clockwise seen from outside; flat normals.",
    ]
    obj.write(os.path.join(ROOT, "assets", "meshes", "drawer_handle.obj"), header)


def write_png(path, width, height, pixel):
    """8-bit RGB PNG; pixel(x, y) -> (r, g, b) with y = 0 the top row."""
    raw = b"".join(b"\x00" + bytes(c for x in range(width) for c in pixel(x, y)) for y in range(height))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)) +
           chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))
    with open(path, "wb") as out:
        out.write(png)


def textures():
    tex = os.path.join(ROOT, "assets", "textures")
    write_png(os.path.join(tex, "checker.png"), 64, 64,
              lambda x, y: (200, 200, 200) if ((x // 8) + (y // 8)) % 2 == 0 else (90, 90, 90))

    def quadrant(x, y):
        left, top = x < 4, y < 4
        if top:
            return (255, 0, 0) if left else (0, 255, 0)
        return (0, 0, 255) if left else (255, 255, 255)

    write_png(os.path.join(tex, "uv_quadrants.png"), 8, 8, quadrant)


def main():
    os.makedirs(os.path.join(ROOT, "assets", "meshes"), exist_ok=True)
    os.makedirs(os.path.join(ROOT, "assets", "textures"), exist_ok=True)
    t_block()
    mug()
    drawer_handle()
    textures()


if __name__ == "__main__":
    main()
