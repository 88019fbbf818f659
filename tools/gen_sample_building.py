#!/usr/bin/python3
"""Writes sim/scenes/sample_building.ifc: the three-storey educational building of seed 000 as IFC4.

Usage:
  tools/gen_sample_building.py [--out PATH]   write the file (default sim/scenes/sample_building.ifc)
  tools/gen_sample_building.py --check        regenerate to a temporary file; exit 1 if the committed one differs

Python 3 standard library only. The output is byte-for-byte deterministic: GlobalIds are derived from stable
names, entity numbers follow the emission order, there are no timestamps and numbers use the C locale.

How the seed's numbers are read (seed 000, sections 2.1 and 3.1.1):
- "29 independent spaces" are all IfcSpace objects of the three storeys together (10 + 10 + 9): 7 hallway
  spaces (corridors and the entrance lobby), 6 staircase spaces (two stairwells on each storey) and 16 rooms.
- "60 columns, 39 windows" are totals for the whole building (20 columns and 13 windows on each storey).
- "59 connecting passageways" are the horizontal passages of all storeys: every IfcDoor (interior doors and
  the 5 exterior doors of the ground floor, 55 in all) plus every open passage between two hallway spaces
  (a pair of virtual IfcRelSpaceBoundary records sharing one IfcVirtualElement, 4 in all). The stair flights
  are vertical connections and are not counted: 2 stairwells x 2 storey transitions = 4 IfcStair, each a
  half-turn stair of 2 IfcStairFlight and a landing slab.
- "The first floor covers a gross area of 930 square meters": every storey has the same 930 m2 outline (an L:
  50 m x 15 m main wing plus a 15 m x 12 m wing). The spaces tile the outline: boundaries between spaces lie on
  the interior wall centrelines and spaces reach the outer face of the exterior walls, so the union of the
  space footprints of each storey is also 930 m2. The upper floor slabs lose the two stairwell voids.
- Space names are room numbers whose first digit is the storey (the seed's Type-Floor-ID examples H102,
  H105, H201, H205, S206 and R230 exist as spaces 102, 105, 201, 205, 206 and 230).
"""
import argparse
import hashlib
import os
import sys
import tempfile

# ----------------------------------------------------------------------------------------------- dimensions
STOREY_HEIGHT = 3.6          # storey elevations 0, 3.6, 7.2 m (top of the floor slab)
SLAB_T = 0.25                # floor slabs hang below the storey elevation
CLEAR_H = STOREY_HEIGHT - SLAB_T   # walls, columns and spaces end under the next slab
EXT_T = 0.3                  # exterior walls lie inside the outline
INT_T = 0.2                  # interior walls are centred on the boundary between two spaces
OUTLINE = [(0, 0), (50, 0), (50, 27), (35, 27), (35, 15), (0, 15)]   # exterior face, CCW, 750 + 180 m2

DOOR_TYPES = {   # width, height, IfcDoorTypeOperationEnum
    'D09': (0.9, 2.1, 'SINGLE_SWING_LEFT'),
    'D10': (1.0, 2.1, 'SINGLE_SWING_RIGHT'),
    'D12': (1.2, 2.1, 'DOUBLE_DOOR_SINGLE_SWING'),
    'D18': (1.8, 2.4, 'DOUBLE_DOOR_SINGLE_SWING'),
}
WINDOW_TYPES = {  # width, height, sill, IfcWindowTypePartitioningEnum
    'W15': (1.5, 1.5, 0.9, 'DOUBLE_PANEL_VERTICAL'),
    'W12': (1.2, 1.2, 1.2, 'SINGLE_PANEL'),
}

# Half-turn stairs, stacked in the same stairwell on every storey. Stair frame: origin at the inner wall
# faces on the door side, u the climbing direction of the first flight, v = u turned +90 degrees.
# Along u: 1.5 m floor landing, 9 treads of 0.28 m, then the mid landing up to the far wall (5.6 m).
STAIRS = [
    dict(key='W', name='Stair West', origin=(3.9, 9.1), u=(0, 1), space='06'),
    dict(key='E', name='Stair East', origin=(44.1, 23.1), u=(1, 0), space='07'),
]
STAIR_W, STAIR_RUN = 3.6, 5.6            # clear width (along v) and length (along u) of the stairwell
FLOOR_LANDING, FLIGHT_W = 1.5, 1.6
RISERS, RISER_H, TREAD = 10, 0.18, 0.28  # per flight: 2 flights x 10 x 0.18 m = 3.6 m

# Columns are the same on every storey: (x, y, size). Facade columns sit in the exterior walls, corridor
# columns stand against the corridor walls, so every column lies inside exactly one space.
COLUMNS = ([(x, 0.15, 0.3) for x in (0.15, 10.5, 25, 39.5, 49.85)]
           + [(x, 14.85, 0.3) for x in (0.15, 12.5, 23.5)]
           + [(35.15, 26.85, 0.3), (49.85, 26.85, 0.3), (49.85, 15.0, 0.3), (35.15, 15.15, 0.3)]
           + [(x, y, 0.4) for y in (6.3, 8.7) for x in (5, 15, 27, 35)])


def R(x0, y0, x1, y1):
    return ('rect', [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])


def P(*pts):
    return ('poly', list(pts))


CORRIDOR_EAST = P((25, 6), (44, 6), (44, 27), (41, 27), (41, 9), (25, 9))


def EAST_L(x):      # south-east room from x, turning north along the east facade
    return P((x, 0), (50, 0), (50, 23), (44, 23), (44, 6), (x, 6))


def NORTH_L(x):     # north room from x, turning north into the wing
    return P((x, 9), (41, 9), (41, 27), (35, 27), (35, 15), (x, 15))


# Spaces: (number, kind, LongName, footprint, rotation of the space's placement in degrees).
# Kinds: H hallway, S staircase, R room. Doors: (space, other space or None for an exterior door, x, y,
# type) with (x, y) the door centre on the shared boundary. Open: pairs of spaces whose whole shared
# boundary is an open passage. Windows: (x, y, type) on the outline.
FLOORS = [
    dict(name='Level 1', long_name='Ground floor', spaces=[
        ('101', 'H', 'Lobby', R(20, 0, 30, 9), 0),
        ('102', 'H', 'Corridor West', R(0, 6, 20, 9), 0),
        ('105', 'H', 'Corridor East', P((30, 6), (44, 6), (44, 27), (41, 27), (41, 9), (30, 9)), 0),
        ('106', 'S', 'Stair West', R(0, 9, 4, 15), 90),
        ('107', 'S', 'Stair East', R(44, 23, 50, 27), 0),
        ('110', 'R', 'Classroom', R(0, 0, 12, 6), 0),
        ('112', 'R', 'Toilets', R(12, 0, 20, 6), 270),
        ('116', 'R', 'Cafeteria', EAST_L(30), 0),
        ('120', 'R', 'Laboratory', R(4, 9, 22, 15), 180),
        ('130', 'R', 'Library', NORTH_L(22), 180),
    ], open=[('102', '101'), ('101', '105')], doors=[
        ('101', None, 27.5, 0, 'D18'), ('102', None, 0, 7.5, 'D12'), ('105', None, 42.5, 27, 'D12'),
        ('116', None, 50, 14, 'D10'), ('116', None, 46, 0, 'D12'),
        ('102', '106', 2, 9, 'D12'), ('105', '107', 44, 25, 'D12'),
        ('102', '110', 3, 6, 'D10'), ('102', '110', 10, 6, 'D10'),
        ('102', '112', 13.5, 6, 'D09'), ('102', '112', 18.5, 6, 'D09'),
        ('102', '120', 8, 9, 'D10'), ('102', '120', 18, 9, 'D10'),
        ('101', '130', 26, 9, 'D12'), ('105', '130', 33, 9, 'D10'), ('105', '130', 41, 20, 'D10'),
        ('101', '116', 30, 3, 'D18'), ('105', '116', 33, 6, 'D10'), ('105', '116', 38, 6, 'D10'),
        ('105', '116', 44, 12, 'D10'),
    ], windows=[
        (3, 0, 'W15'), (7, 0, 'W15'), (16, 0, 'W12'), (22.5, 0, 'W15'), (33, 0, 'W15'), (43, 0, 'W15'),
        (50, 4, 'W15'), (50, 19, 'W15'), (8, 15, 'W15'), (16.5, 15, 'W15'), (28, 15, 'W15'),
        (35, 21, 'W15'), (0, 12, 'W12'),
    ]),
    dict(name='Level 2', long_name='First floor', spaces=[
        ('201', 'H', 'Corridor West', R(0, 6, 25, 9), 0),
        ('205', 'H', 'Corridor East', CORRIDOR_EAST, 0),
        ('206', 'S', 'Stair West', R(0, 9, 4, 15), 90),
        ('207', 'S', 'Stair East', R(44, 23, 50, 27), 0),
        ('210', 'R', 'Classroom', R(0, 0, 14, 6), 0),
        ('212', 'R', 'Classroom', R(14, 0, 26, 6), 0),
        ('214', 'R', 'B\u00fcro', R(26, 0, 38, 6), 270),
        ('216', 'R', 'Chemistry Laboratory', EAST_L(38), 0),
        ('220', 'R', 'Computer Lab', R(4, 9, 22, 15), 180),
        ('230', 'R', 'Lecture Hall', NORTH_L(22), 180),
    ], open=[('201', '205')], doors=[
        ('201', '206', 2, 9, 'D12'), ('205', '207', 44, 25, 'D12'),
        ('201', '210', 3, 6, 'D10'), ('201', '210', 12.5, 6, 'D10'),
        ('201', '212', 19, 6, 'D10'), ('201', '212', 23, 6, 'D10'),
        ('205', '214', 30, 6, 'D10'), ('205', '214', 36.5, 6, 'D10'),
        ('205', '216', 40.5, 6, 'D10'), ('205', '216', 44, 15, 'D10'), ('205', '216', 44, 20, 'D10'),
        ('201', '220', 8, 9, 'D10'), ('201', '220', 18, 9, 'D10'),
        ('205', '230', 28, 9, 'D12'), ('205', '230', 37, 9, 'D10'), ('205', '230', 41, 20, 'D10'),
        ('210', '212', 14, 3, 'D09'), ('214', '216', 38, 3, 'D09'), ('220', '230', 22, 12, 'D09'),
    ], windows=[
        (3.5, 0, 'W15'), (7.5, 0, 'W15'), (17, 0, 'W15'), (21.5, 0, 'W15'), (29, 0, 'W15'),
        (34, 0, 'W15'), (43, 0, 'W15'), (50, 10, 'W15'), (50, 18, 'W15'), (8, 15, 'W15'),
        (17, 15, 'W15'), (28, 15, 'W15'), (35, 21, 'W15'),
    ]),
    dict(name='Level 3', long_name='Second floor', spaces=[
        ('301', 'H', 'Flur West', R(0, 6, 25, 9), 0),
        ('305', 'H', 'Flur Ost', CORRIDOR_EAST, 0),
        ('306', 'S', 'Treppenhaus West', R(0, 9, 4, 15), 90),
        ('307', 'S', 'Treppenhaus Ost', R(44, 23, 50, 27), 0),
        ('310', 'R', 'Classroom', R(0, 0, 14, 6), 0),
        ('312', 'R', 'MEP Room', R(14, 0, 22, 6), 0),
        ('314', 'R', 'K\u00fcche', R(22, 0, 30, 6), 90),
        ('316', 'R', 'Physics Laboratory', EAST_L(30), 0),
        ('320', 'R', 'Assembly Hall', NORTH_L(4), 180),
    ], open=[('301', '305')], doors=[
        ('301', '306', 2, 9, 'D12'), ('305', '307', 44, 25, 'D12'),
        ('301', '310', 3, 6, 'D10'), ('301', '310', 12, 6, 'D10'),
        ('301', '312', 18, 6, 'D09'), ('305', '314', 29, 6, 'D10'),
        ('305', '316', 37, 6, 'D10'), ('305', '316', 42, 6, 'D10'), ('305', '316', 44, 16, 'D10'),
        ('301', '320', 10, 9, 'D12'), ('301', '320', 20, 9, 'D12'), ('305', '320', 30, 9, 'D12'),
        ('305', '320', 38, 9, 'D12'), ('305', '320', 41, 13, 'D10'), ('305', '320', 41, 21, 'D10'),
        ('314', '316', 30, 3, 'D09'),
    ], windows=[
        (3.5, 0, 'W15'), (7.5, 0, 'W15'), (0, 3, 'W12'), (18, 0, 'W15'), (28, 0, 'W12'),
        (33, 0, 'W15'), (43, 0, 'W15'), (50, 10, 'W15'), (50, 18, 'W15'), (8, 15, 'W15'),
        (17, 15, 'W15'), (28, 15, 'W15'), (35, 21, 'W15'),
    ]),
]
EXPECTED = dict(spaces=29, columns=60, windows=39, passages=59)

# ------------------------------------------------------------------------------------------ plan geometry
ROT = {0: (1, 0), 90: (0, 1), 180: (-1, 0), 270: (0, -1)}


def area(poly):
    return sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(poly, poly[1:] + poly[:1])) / 2.0


def edges(poly):
    return list(zip(poly, poly[1:] + poly[:1]))


def on_segment(p, a, b, eps=1e-9):
    cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
    return (abs(cross) < eps and min(a[0], b[0]) - eps <= p[0] <= max(a[0], b[0]) + eps
            and min(a[1], b[1]) - eps <= p[1] <= max(a[1], b[1]) + eps)


def unit(a, b):
    length = abs(b[0] - a[0]) + abs(b[1] - a[1])       # plan edges are axis-aligned
    return ((b[0] - a[0]) / length, (b[1] - a[1]) / length), length


def to_local(p, origin, xdir):
    """Plan point p in a frame at origin whose x axis is xdir (unit)."""
    dx, dy = p[0] - origin[0], p[1] - origin[1]
    return (dx * xdir[0] + dy * xdir[1], -dx * xdir[1] + dy * xdir[0])


def pieces_of(a, b):
    """Splits an axis-aligned edge into 0.5 m pieces keyed (orientation, line, start) in half metres."""
    (d, length) = unit(a, b)
    if a[1] == b[1]:
        lo, hi = sorted((a[0], b[0]))
        return [('h', round(a[1] * 2), k) for k in range(round(lo * 2), round(hi * 2))], d
    lo, hi = sorted((a[1], b[1]))
    return [('v', round(a[0] * 2), k) for k in range(round(lo * 2), round(hi * 2))], d


def span_keys(orient, line, c0, c1):
    return [(orient, round(line * 2), k) for k in range(round(c0 * 2 - 0.499), round(c1 * 2 + 0.499))]


class Plan:
    """One storey's spaces with the walls, doors, open passages and windows derived from them."""

    def __init__(self, index, floor):
        self.index, self.floor = index, floor
        self.spaces = {}
        for number, kind, long_name, (shape, pts), rot in floor['spaces']:
            poly = [(float(x), float(y)) for x, y in pts]
            if area(poly) < 0:
                poly.reverse()
            self.spaces[number] = dict(number=number, kind=kind, long_name=long_name, shape=shape,
                                       poly=poly, rot=rot)
        self.pieces = {}    # piece -> [(space number, CCW direction of that space's edge)]
        for s in self.spaces.values():
            for a, b in edges(s['poly']):
                keys, d = pieces_of(a, b)
                for key in keys:
                    self.pieces.setdefault(key, []).append((s['number'], d))
        outline = set()
        for a, b in edges(OUTLINE):
            outline.update(pieces_of(a, b)[0])
        for key, owners in self.pieces.items():
            assert len(owners) == 2 or (len(owners) == 1 and key in outline), (floor['name'], key, owners)
        assert outline <= set(self.pieces), floor['name'] + ': the spaces do not cover the outline'
        assert abs(sum(area(s['poly']) for s in self.spaces.values()) - area(OUTLINE)) < 1e-6
        self.open_pairs = {frozenset(p) for p in floor['open']}
        self._walls()
        self._passages()
        self._doors()
        self._windows()

    def pair(self, key):
        return frozenset(n for n, _ in self.pieces.get(key, []))

    def _walls(self):
        self.walls = []
        for i, (a, b) in enumerate(edges(OUTLINE)):
            d, length = unit(a, b)
            keys = pieces_of(a, b)[0]
            self.walls.append(dict(ext=True, start=a, end=b, dir=d, length=length, keys=set(keys),
                                   edge=i, thickness=EXT_T))
        lines = {}
        for key, owners in sorted(self.pieces.items()):
            if len(owners) == 2 and self.pair(key) not in self.open_pairs:
                lines.setdefault(key[:2], []).append(key[2])
        for (orient, line2), ks in sorted(lines.items()):
            run = [ks[0]]
            for k in ks[1:] + [None]:
                if k is not None and k == run[-1] + 1:
                    run.append(k)
                    continue
                c0, c1, line = run[0] / 2.0, (run[-1] + 1) / 2.0, line2 / 2.0
                pt = (lambda c: (c, line)) if orient == 'h' else (lambda c: (line, c))
                if any(on_segment(pt(c0), p, q) for p, q in edges(OUTLINE)):
                    c0 += EXT_T
                if any(on_segment(pt(c1), p, q) for p, q in edges(OUTLINE)):
                    c1 -= EXT_T
                self.walls.append(dict(ext=False, start=pt(c0), end=pt(c1), dir=ROT[0 if orient == 'h' else 90],
                                       length=c1 - c0, keys={(orient, line2, k) for k in run},
                                       thickness=INT_T))
                run = [k]
        for w in self.walls:
            w['spaces'] = sorted({n for key in w['keys'] for n, _ in self.pieces[key]})
            w['openings'] = []

    def host(self, x, y, width, spaces):
        """The wall and span pieces of an opening of this width centred at (x, y), checked against spaces."""
        for orient, along, line in (('h', x, y), ('v', y, x)):
            keys = span_keys(orient, line, along - width / 2, along + width / 2)
            if all(self.pair(k) == frozenset(spaces) for k in keys):
                for w in self.walls:
                    if set(keys) <= w['keys']:
                        return w, keys
        raise AssertionError('%s: no wall between %s at (%s, %s)' % (self.floor['name'], spaces, x, y))

    def _passages(self):
        self.passages = []
        for pair in sorted(sorted(p) for p in self.open_pairs):
            keys = sorted(k for k in self.pieces if self.pair(k) == frozenset(pair))
            assert keys and all(k[:2] == keys[0][:2] and k[2] == keys[0][2] + i for i, k in enumerate(keys))
            self.passages.append(dict(spaces=pair, keys=keys))

    def _doors(self):
        self.doors = []
        for a, b, x, y, t in self.floor['doors']:
            spaces = [a] if b is None else [a, b]
            wall, keys = self.host(x, y, DOOR_TYPES[t][0], spaces)
            door = dict(spaces=spaces, centre=(float(x), float(y)), type=t, wall=wall, keys=keys,
                        external=b is None, n=len(self.doors) + 1)
            wall['openings'].append(door)
            self.doors.append(door)

    def _windows(self):
        self.windows = []
        for x, y, t in self.floor['windows']:
            a, b = next(e for e in edges(OUTLINE) if on_segment((x, y), *e))
            orient, line, along = ('h', y, x) if a[1] == b[1] else ('v', x, y)
            owner = self.pieces[span_keys(orient, line, along - 0.01, along + 0.01)[0]][0][0]
            wall, keys = self.host(x, y, WINDOW_TYPES[t][0], [owner])
            window = dict(space=owner, centre=(float(x), float(y)), type=t, wall=wall, keys=keys,
                          n=len(self.windows) + 1)
            wall['openings'].append(window)
            self.windows.append(window)

    def column_space(self, x, y):
        inside = [s['number'] for s in self.spaces.values() if strictly_inside((x, y), s['poly'])]
        assert len(inside) == 1, (self.floor['name'], x, y, inside)
        return inside[0]


def strictly_inside(p, poly, margin=0.05):
    if any(on_segment(p, a, b, margin) for a, b in edges(poly)):
        return False
    inside = False
    for a, b in edges(poly):
        if (a[1] > p[1]) != (b[1] > p[1]) and p[0] < a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]):
            inside = not inside
    return inside


# --------------------------------------------------------------------------------------------- STEP text
class Ref:
    __slots__ = ('id',)

    def __init__(self, n):
        self.id = n


class Enum(str):
    pass


class Typed:
    def __init__(self, name, value):
        self.name, self.value = name, value


STAR = object()
GUID_CHARS = '0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz_$'


def ifc_guid(key):
    """A 22-character IFC GlobalId (128 bits, IFC base64) derived from a stable name."""
    n = int.from_bytes(hashlib.md5(('sitenav/sample_building/' + key).encode('utf-8')).digest(), 'big')
    return ''.join(GUID_CHARS[(n >> (6 * (21 - i))) & 63] for i in range(22))


def step_string(s):
    out, i = [], 0
    while i < len(s):
        ch = s[i]
        if ord(ch) >= 128:      # ISO 10303-21 \X2\ block: UTF-16 code units in hex
            j = i
            while j < len(s) and ord(s[j]) >= 128:
                j += 1
            out.append('\\X2\\' + ''.join('%04X' % ord(c) for c in s[i:j]) + '\\X0\\')
            i = j
            continue
        out.append("''" if ch == "'" else '\\\\' if ch == '\\' else ch)
        i += 1
    return "'" + ''.join(out) + "'"


def number(x):
    """C-locale STEP real with at most 6 decimals: 3.6 -> '3.6', 3.0 -> '3.', -0.0 -> '0.'."""
    return '0.' if abs(x) < 5e-7 else ('%.6f' % x).rstrip('0')


def fmt(v):
    if v is None:
        return '$'
    if v is STAR:
        return '*'
    if isinstance(v, Ref):
        return '#%d' % v.id
    if isinstance(v, Enum):
        return '.%s.' % v
    if isinstance(v, str):
        return step_string(v)
    if isinstance(v, bool):
        return '.T.' if v else '.F.'
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return number(v)
    if isinstance(v, Typed):
        return '%s(%s)' % (v.name, fmt(v.value))
    return '(' + ','.join(fmt(x) for x in v) + ')'


class Step:
    def __init__(self):
        self.lines, self.guids, self.dirs = [], set(), {}

    def add(self, entity, *args):
        self.lines.append('#%d= %s(%s);' % (len(self.lines) + 1, entity, ','.join(fmt(a) for a in args)))
        return Ref(len(self.lines))

    def guid(self, key):
        g = ifc_guid(key)
        assert g not in self.guids, key
        self.guids.add(g)
        return g

    def point(self, *xyz):
        return self.add('IFCCARTESIANPOINT', tuple(float(c) for c in xyz))

    def direction(self, *xyz):
        key = tuple(float(c) for c in xyz)
        if key not in self.dirs:
            self.dirs[key] = self.add('IFCDIRECTION', key)
        return self.dirs[key]

    def axis3(self, loc=(0, 0, 0), x=None, z=None):
        """IfcAxis2Placement3D; identity axes are written as $ the way Revit does."""
        x, z = tuple(x or (1, 0, 0)), tuple(z or (0, 0, 1))
        if x == (1, 0, 0) and z == (0, 0, 1):
            return self.add('IFCAXIS2PLACEMENT3D', self.point(*loc), None, None)
        return self.add('IFCAXIS2PLACEMENT3D', self.point(*loc), self.direction(*z), self.direction(*x))

    def placement(self, rel, loc=(0, 0, 0), x=None, z=None):
        return self.add('IFCLOCALPLACEMENT', rel, self.axis3(loc, x, z))

    def polyline(self, pts, closed=True):
        refs = [self.point(*p) for p in pts]
        return self.add('IFCPOLYLINE', refs + refs[:1] if closed else refs)

    def rect_profile(self, cx, cy, xdim, ydim, xdir=(1, 0)):
        pos = self.add('IFCAXIS2PLACEMENT2D', self.point(cx, cy),
                       None if tuple(xdir) == (1, 0) else self.direction(*xdir))
        return self.add('IFCRECTANGLEPROFILEDEF', Enum('AREA'), None, pos, float(xdim), float(ydim))

    def body(self, ctx, profile, depth, position=None, rep_type='SweptSolid', extra=()):
        solid = self.add('IFCEXTRUDEDAREASOLID', profile, position or self.axis3(),
                         self.direction(0, 0, 1), float(depth))
        rep = self.add('IFCSHAPEREPRESENTATION', ctx['body'], 'Body', rep_type, (solid,))
        return self.add('IFCPRODUCTDEFINITIONSHAPE', None, None, (rep,) + tuple(extra))


# ------------------------------------------------------------------------------------------------ emitters
def emit_project(st):
    person = st.add('IFCPERSON', None, 'Generator', 'SiteNav', None, None, None, None, None)
    org = st.add('IFCORGANIZATION', None, 'SiteNav', 'SiteNav sample scenes', None, None)
    owner = st.add('IFCPERSONANDORGANIZATION', person, org, None)
    app = st.add('IFCAPPLICATION', org, '1.0', 'SiteNav sample building generator', 'gen_sample_building')
    oh = st.add('IFCOWNERHISTORY', owner, app, None, Enum('ADDED'), None, None, None, 1700000000)
    units = [st.add('IFCSIUNIT', STAR, Enum(t), None, Enum(n)) for t, n in (
        ('LENGTHUNIT', 'METRE'), ('AREAUNIT', 'SQUARE_METRE'), ('VOLUMEUNIT', 'CUBIC_METRE'),
        ('PLANEANGLEUNIT', 'RADIAN'), ('TIMEUNIT', 'SECOND'))]
    unit_assignment = st.add('IFCUNITASSIGNMENT', units)
    model = st.add('IFCGEOMETRICREPRESENTATIONCONTEXT', None, 'Model', 3, 1e-5,
                   st.add('IFCAXIS2PLACEMENT3D', st.point(0, 0, 0), st.direction(0, 0, 1),
                          st.direction(1, 0, 0)), st.direction(0, 1))
    ctx = {name: st.add('IFCGEOMETRICREPRESENTATIONSUBCONTEXT', name, 'Model', STAR, STAR, STAR, STAR,
                        model, None, Enum(view), None)
           for name, view in (('Body', 'MODEL_VIEW'), ('Axis', 'GRAPH_VIEW'), ('FootPrint', 'MODEL_VIEW'))}
    ctx = dict(body=ctx['Body'], axis=ctx['Axis'], footprint=ctx['FootPrint'], oh=oh)
    project = st.add('IFCPROJECT', st.guid('project'), oh, 'SiteNav Sample Building',
                     'Three-storey educational building (seed 000 case study)', None,
                     'Educational building, 3 storeys, 930 m2 per storey', 'Construction', (model,), unit_assignment)
    site_lp = st.placement(None)
    site = st.add('IFCSITE', st.guid('site'), oh, 'Site', None, None, site_lp, None, None,
                  Enum('ELEMENT'), None, None, 0.0, None, None)
    building_lp = st.placement(site_lp)
    building = st.add('IFCBUILDING', st.guid('building'), oh, 'Teaching Building', None, None,
                      building_lp, None, 'Educational building', Enum('ELEMENT'), 0.0, None, None)
    st.add('IFCRELAGGREGATES', st.guid('aggregates:project'), oh, None, None, project, (site,))
    st.add('IFCRELAGGREGATES', st.guid('aggregates:site'), oh, None, None, site, (building,))
    return ctx, building, building_lp


def emit_space(st, ctx, s, storey_lp):
    poly = s['poly']
    xs, ys = [p[0] for p in poly], [p[1] for p in poly]
    corner = {0: (min(xs), min(ys)), 90: (max(xs), min(ys)), 180: (max(xs), max(ys)),
              270: (min(xs), max(ys))}[s['rot']]
    xdir = ROT[s['rot']]
    local = [to_local(p, corner, xdir) for p in poly]
    if s['shape'] == 'rect':
        lx, ly = [p[0] for p in local], [p[1] for p in local]
        w, h = max(lx) - min(lx), max(ly) - min(ly)
        if s['rot'] == 0 and s['kind'] == 'R':      # some profiles carry their own rotation
            profile = st.rect_profile(w / 2, h / 2, h, w, (0, 1))
        else:
            profile = st.rect_profile(w / 2, h / 2, w, h)
    else:
        profile = st.add('IFCARBITRARYCLOSEDPROFILEDEF', Enum('AREA'), None, st.polyline(local))
    lp = st.placement(storey_lp, (corner[0], corner[1], 0), (xdir[0], xdir[1], 0))
    shape = st.body(ctx, profile, CLEAR_H)
    s['ref'] = st.add('IFCSPACE', st.guid('space:' + s['number']), ctx['oh'], s['number'], None, None, lp,
                      shape, s['long_name'], Enum('ELEMENT'), Enum('SPACE'), None)
    s['corner'], s['xdir'] = corner, xdir
    q = [st.add('IFCQUANTITYAREA', 'GrossFloorArea', None, None, area(poly), None),
         st.add('IFCQUANTITYLENGTH', 'Height', None, None, CLEAR_H, None)]
    qset = st.add('IFCELEMENTQUANTITY', st.guid('qto:' + s['number']), ctx['oh'], 'BaseQuantities', None,
                  None, q)
    st.add('IFCRELDEFINESBYPROPERTIES', st.guid('defines:qto:' + s['number']), ctx['oh'], None, None,
           (s['ref'],), qset)


def emit_wall(st, ctx, w, storey_lp, key):
    d, L, t = w['dir'], w['length'], w['thickness']
    w['lp'] = st.placement(storey_lp, (w['start'][0], w['start'][1], 0), (d[0], d[1], 0))
    if w['ext']:        # mitred outline strip: outer face on local y = 0, inner face on y = t
        n = len(OUTLINE)
        i = w['edge']
        inset = []
        for j in (i, (i + 1) % n):
            (dp, _), (dn, _) = unit(OUTLINE[j - 1], OUTLINE[j]), unit(OUTLINE[j], OUTLINE[(j + 1) % n])
            inset.append((OUTLINE[j][0] - t * (dp[1] + dn[1]), OUTLINE[j][1] + t * (dp[0] + dn[0])))
        q0, q1 = (to_local(q, w['start'], d) for q in inset)
        profile = st.add('IFCARBITRARYCLOSEDPROFILEDEF', Enum('AREA'), None,
                         st.polyline([(0, 0), (L, 0), q1, q0]))
        axis_pts = [(0, t / 2), (L, t / 2)]
    else:
        profile = st.rect_profile(L / 2, 0, L, t)
        axis_pts = [(0, 0), (L, 0)]
    axis = st.add('IFCSHAPEREPRESENTATION', ctx['axis'], 'Axis', 'Curve2D',
                  (st.polyline(axis_pts, closed=False),))
    shape = st.body(ctx, profile, CLEAR_H, extra=(axis,))
    if w['ext']:
        w['ref'] = st.add('IFCWALLSTANDARDCASE', st.guid(key), ctx['oh'], 'Exterior Wall', None,
                          'Concrete 300', w['lp'], shape, key.split(':', 1)[1], Enum('STANDARD'))
    else:
        w['ref'] = st.add('IFCWALL', st.guid(key), ctx['oh'], 'Interior Wall', None, 'Masonry 200',
                          w['lp'], shape, key.split(':', 1)[1], Enum('PARTITIONING'))


def emit_opening(st, ctx, w, item, width, height, sill, key):
    """An IfcOpeningElement in the host wall at the item's centre, on the wall's centreline."""
    t = w['thickness']
    s = to_local(item['centre'], w['start'], w['dir'])[0]
    yc = t / 2 if w['ext'] else 0.0
    lp = st.placement(w['lp'], (s, yc, sill))
    pos = st.axis3((0, -t / 2 - 0.05, height / 2), x=(1, 0, 0), z=(0, 1, 0))
    shape = st.body(ctx, st.rect_profile(0, 0, width, height), t + 0.1, position=pos)
    opening = st.add('IFCOPENINGELEMENT', st.guid(key + ':opening'), ctx['oh'], 'Opening', None, None, lp,
                     shape, None, Enum('OPENING'))
    st.add('IFCRELVOIDSELEMENT', st.guid(key + ':voids'), ctx['oh'], None, None, w['ref'], opening)
    return opening, lp


def emit_door(st, ctx, plan, door, key):
    width, height, operation = DOOR_TYPES[door['type']]
    opening, op_lp = emit_opening(st, ctx, door['wall'], door, width, height, 0.0, key)
    if door['n'] % 2:       # the door's origin is at a jamb, as in ArchiCAD; half of them swing the other way
        lp = st.placement(op_lp, (-width / 2, 0, 0))
    else:
        lp = st.placement(op_lp, (width / 2, 0, 0), (-1, 0, 0))
    shape = st.body(ctx, st.rect_profile(width / 2, 0, width, 0.05), height)
    name = 'Exterior Door' if door['external'] else 'Door'
    door['ref'] = st.add('IFCDOOR', st.guid(key), ctx['oh'], name, None, door['type'], lp, shape,
                         'D%d.%02d' % (plan.index + 1, door['n']), float(height), float(width),
                         Enum('DOOR'), Enum(operation), None)
    st.add('IFCRELFILLSELEMENT', st.guid(key + ':fills'), ctx['oh'], None, None, opening, door['ref'])


def emit_window(st, ctx, plan, window, key):
    width, height, sill, partitioning = WINDOW_TYPES[window['type']]
    opening, op_lp = emit_opening(st, ctx, window['wall'], window, width, height, sill, key)
    lp = st.placement(op_lp, (-width / 2, 0, 0))
    shape = st.body(ctx, st.rect_profile(width / 2, 0, width, 0.08), height)
    window['ref'] = st.add('IFCWINDOW', st.guid(key), ctx['oh'], 'Window', None, window['type'], lp, shape,
                           'W%d.%02d' % (plan.index + 1, window['n']), float(height), float(width),
                           Enum('WINDOW'), Enum(partitioning), None)
    st.add('IFCRELFILLSELEMENT', st.guid(key + ':fills'), ctx['oh'], None, None, opening, window['ref'])


def emit_slab(st, ctx, storey_lp, level, key, z, predefined, voids):
    lp = st.placement(storey_lp, (0, 0, z))
    outer = st.polyline(OUTLINE)
    if voids:
        profile = st.add('IFCARBITRARYPROFILEDEFWITHVOIDS', Enum('AREA'), None, outer,
                         [st.polyline(v) for v in voids])
    else:
        profile = st.add('IFCARBITRARYCLOSEDPROFILEDEF', Enum('AREA'), None, outer)
    shape = st.body(ctx, profile, SLAB_T)
    name = {'BASESLAB': 'Ground Slab', 'FLOOR': 'Floor Slab', 'ROOF': 'Roof Slab'}[predefined]
    return st.add('IFCSLAB', st.guid(key), ctx['oh'], name, None, 'Concrete 250', lp, shape,
                  'SL%d%s' % (level, 'R' if predefined == 'ROOF' else ''), Enum(predefined))


def stair_frame(stair):
    u = stair['u']
    return stair['origin'], u, (-u[1], u[0])


def stairwell_void(stair):
    """The slab void over a stairwell (everything beyond the floor landing), in storey coordinates."""
    (ox, oy), u, v = stair_frame(stair)
    pt = lambda a, b: (ox + a * u[0] + b * v[0], oy + a * u[1] + b * v[1])
    poly = [pt(FLOOR_LANDING, 0), pt(STAIR_RUN, 0), pt(STAIR_RUN, STAIR_W), pt(FLOOR_LANDING, STAIR_W)]
    return poly if area(poly) > 0 else poly[::-1]


def emit_stair(st, ctx, stair, level, storey_lp):
    """A half-turn stair from storey `level` to the next: two flights and a mid landing."""
    (ox, oy), u, _ = stair_frame(stair)
    key = 'stair:%s:%d' % (stair['key'], level)
    lp = st.placement(storey_lp, (ox, oy, 0), (u[0], u[1], 0))
    run = (RISERS - 1) * TREAD
    footprint = st.add('IFCSHAPEREPRESENTATION', ctx['footprint'], 'FootPrint', 'GeometricCurveSet', (
        st.add('IFCGEOMETRICCURVESET', (st.polyline([(FLOOR_LANDING, 0), (STAIR_RUN, 0),
                                                      (STAIR_RUN, STAIR_W), (FLOOR_LANDING, STAIR_W)]),)),))
    stair_ref = st.add('IFCSTAIR', st.guid(key), ctx['oh'], '%s %d-%d' % (stair['name'], level + 1, level + 2),
                       None, 'Half-turn stair 20 x 180/280', lp,
                       st.add('IFCPRODUCTDEFINITIONSHAPE', None, None, (footprint,)),
                       'ST-%s%d' % (stair['key'], level + 1), Enum('HALF_TURN_STAIR'))
    steps = []
    for k in range(RISERS):
        steps += [(k * TREAD, k * RISER_H), (k * TREAD, (k + 1) * RISER_H)]
    profile_pts = steps + [(run, RISERS * RISER_H - 0.3)]     # treads and risers, then the soffit
    parts = []
    for f, (loc, xdir) in enumerate((((FLOOR_LANDING, 0, 0), None),
                                     ((FLOOR_LANDING + run, STAIR_W, RISERS * RISER_H), (-1, 0, 0)))):
        flp = st.placement(lp, loc, xdir)
        profile = st.add('IFCARBITRARYCLOSEDPROFILEDEF', Enum('AREA'), None, st.polyline(profile_pts))
        pos = st.axis3((0, FLIGHT_W, 0), x=(1, 0, 0), z=(0, -1, 0))
        shape = st.body(ctx, profile, FLIGHT_W, position=pos)
        parts.append(st.add('IFCSTAIRFLIGHT', st.guid('%s:flight%d' % (key, f + 1)), ctx['oh'],
                            'Flight %d' % (f + 1), None, None, flp, shape, None, RISERS, RISERS - 1,
                            RISER_H, TREAD, Enum('STRAIGHT')))
    depth = STAIR_RUN - FLOOR_LANDING - run
    llp = st.placement(lp, (FLOOR_LANDING + run, 0, RISERS * RISER_H))
    shape = st.body(ctx, st.rect_profile(depth / 2, STAIR_W / 2, depth, STAIR_W), 0.2,
                    position=st.axis3((0, 0, -0.2)))
    parts.append(st.add('IFCSLAB', st.guid(key + ':landing'), ctx['oh'], 'Landing', None, None, llp, shape,
                        None, Enum('LANDING')))
    st.add('IFCRELAGGREGATES', st.guid(key + ':aggregates'), ctx['oh'], None, None, stair_ref, parts)
    return stair_ref


def boundary_geometry(st, plan, space_no, keys, height, z0=0.0):
    """IfcConnectionSurfaceGeometry of a boundary over pieces `keys`, in the space's coordinate system."""
    s = plan.spaces[space_no]
    d = dict(plan.pieces[keys[0]])[space_no]          # the space's CCW edge direction: outward normal = d x Z
    orient, line2 = keys[0][:2]
    c0, c1 = keys[0][2] / 2.0, (keys[-1][2] + 1) / 2.0
    pt = (lambda c: (c, line2 / 2.0)) if orient == 'h' else (lambda c: (line2 / 2.0, c))
    start = pt(c0) if d[0] + d[1] > 0 else pt(c1)
    loc = to_local(start, s['corner'], s['xdir'])
    dl = to_local((d[0] + s['corner'][0], d[1] + s['corner'][1]), s['corner'], s['xdir'])
    plane = st.add('IFCPLANE', st.axis3((loc[0], loc[1], z0), x=(dl[0], dl[1], 0), z=(dl[1], -dl[0], 0)))
    w = c1 - c0
    outer = st.polyline([(0, 0), (w, 0), (w, height), (0, height)])
    return st.add('IFCCONNECTIONSURFACEGEOMETRY', st.add('IFCCURVEBOUNDEDPLANE', plane, outer, ()), None)


def emit_storey(st, ctx, plan, building_lp, props):
    level = plan.index
    oh = ctx['oh']
    elevation = level * STOREY_HEIGHT
    storey_lp = st.placement(building_lp, (0, 0, elevation))
    storey = st.add('IFCBUILDINGSTOREY', st.guid('storey:%d' % level), oh, plan.floor['name'], None, None,
                    storey_lp, None, plan.floor['long_name'], Enum('ELEMENT'), elevation)
    qset = st.add('IFCELEMENTQUANTITY', st.guid('qto:storey:%d' % level), oh, 'BaseQuantities', None, None,
                  (st.add('IFCQUANTITYAREA', 'GrossFloorArea', None, None, area(OUTLINE), None),))
    st.add('IFCRELDEFINESBYPROPERTIES', st.guid('defines:qto:storey:%d' % level), oh, None, None,
           (storey,), qset)
    for s in plan.spaces.values():
        emit_space(st, ctx, s, storey_lp)
    st.add('IFCRELAGGREGATES', st.guid('aggregates:storey:%d' % level), oh, None, None, storey,
           [s['ref'] for s in plan.spaces.values()])
    contained = []
    for i, w in enumerate(plan.walls):
        emit_wall(st, ctx, w, storey_lp, 'wall:%d-%s%02d' % (level + 1, 'E' if w['ext'] else 'I', i + 1))
        contained.append(w['ref'])
        props['ext_walls' if w['ext'] else 'int_walls'].append(w['ref'])
    for d in plan.doors:
        emit_door(st, ctx, plan, d, 'door:%d:%02d' % (level + 1, d['n']))
        contained.append(d['ref'])
        props['ext_doors' if d['external'] else 'int_doors'].append(d['ref'])
    for w in plan.windows:
        emit_window(st, ctx, plan, w, 'window:%d:%02d' % (level + 1, w['n']))
        contained.append(w['ref'])
        props['windows'].append(w['ref'])
    for i, (x, y, size) in enumerate(COLUMNS):
        plan.column_space(x, y)
        lp = st.placement(storey_lp, (x, y, 0), (0, 1, 0) if size > 0.3 else None)
        shape = st.body(ctx, st.rect_profile(0, 0, size, size), CLEAR_H)
        contained.append(st.add('IFCCOLUMN', st.guid('column:%d:%02d' % (level + 1, i + 1)), oh, 'Column',
                                None, 'RC %d x %d' % (size * 1000, size * 1000), lp, shape,
                                'C%d.%02d' % (level + 1, i + 1), Enum('COLUMN')))
    voids = [stairwell_void(s) for s in STAIRS] if level > 0 else []
    contained.append(emit_slab(st, ctx, storey_lp, level + 1, 'slab:%d' % level, -SLAB_T,
                               'FLOOR' if level else 'BASESLAB', voids))
    if level == len(FLOORS) - 1:
        contained.append(emit_slab(st, ctx, storey_lp, level + 1, 'roof', CLEAR_H, 'ROOF', []))
    if level < len(FLOORS) - 1:
        for stair in STAIRS:
            contained.append(emit_stair(st, ctx, stair, level, storey_lp))
    # Open passages: a virtual element per passage, referenced by the two virtual boundaries.
    for i, p in enumerate(plan.passages):
        key = 'passage:%d:%d' % (level + 1, i + 1)
        a, b = p['keys'][0], p['keys'][-1]
        start = (a[2] / 2.0, a[1] / 2.0) if a[0] == 'h' else (a[1] / 2.0, a[2] / 2.0)
        lp = st.placement(storey_lp, (start[0], start[1], 0), None if a[0] == 'h' else (0, 1, 0))
        p['ref'] = st.add('IFCVIRTUALELEMENT', st.guid(key), oh, 'Open Passage', None, None, lp, None, None)
        contained.append(p['ref'])
        for n in p['spaces']:
            st.add('IFCRELSPACEBOUNDARY', st.guid('%s:%s' % (key, n)), oh, '2ndLevel', '2a',
                   plan.spaces[n]['ref'], p['ref'], boundary_geometry(st, plan, n, p['keys'], CLEAR_H),
                   Enum('VIRTUAL'), Enum('INTERNAL'))
    for d in plan.doors:
        for n in d['spaces']:
            height = DOOR_TYPES[d['type']][1]
            st.add('IFCRELSPACEBOUNDARY', st.guid('boundary:door:%d:%02d:%s' % (level + 1, d['n'], n)), oh,
                   '2ndLevel', '2a', plan.spaces[n]['ref'], d['ref'],
                   boundary_geometry(st, plan, n, d['keys'], height),
                   Enum('PHYSICAL'), Enum('EXTERNAL' if d['external'] else 'INTERNAL'))
    for w in plan.windows:
        st.add('IFCRELSPACEBOUNDARY', st.guid('boundary:window:%d:%02d' % (level + 1, w['n'])), oh,
               '2ndLevel', '2a', plan.spaces[w['space']]['ref'], w['ref'], None, Enum('PHYSICAL'),
               Enum('EXTERNAL'))
    for i, w in enumerate(plan.walls):
        for n in w['spaces']:
            st.add('IFCRELSPACEBOUNDARY', st.guid('boundary:wall:%d:%02d:%s' % (level + 1, i + 1, n)), oh,
                   '2ndLevel', '2a', plan.spaces[n]['ref'], w['ref'], None, Enum('PHYSICAL'),
                   Enum('EXTERNAL' if w['ext'] else 'INTERNAL'))
    st.add('IFCRELCONTAINEDINSPATIALSTRUCTURE', st.guid('contains:storey:%d' % level), oh, None, None,
           contained, storey)
    return storey


def emit_shared_properties(st, ctx, props):
    """Wall layer sets and Pset_*Common, each shared by many elements through one relationship."""
    for group, material, thickness in (('ext_walls', 'Concrete', EXT_T), ('int_walls', 'Masonry', INT_T)):
        layer = st.add('IFCMATERIALLAYER', st.add('IFCMATERIAL', material, None, None), thickness, None,
                       'Core', None, None, None)
        layers = st.add('IFCMATERIALLAYERSET', (layer,), '%s %d' % (material, round(thickness * 1000)), None)
        usage = st.add('IFCMATERIALLAYERSETUSAGE', layers, Enum('AXIS2'), Enum('POSITIVE'), -thickness / 2,
                       None)        # layers centred on the wall's Axis line
        st.add('IFCRELASSOCIATESMATERIAL', st.guid('material:' + group), ctx['oh'], None, None, props[group],
               usage)
    for group, pset_name, external in (('ext_walls', 'Pset_WallCommon', True),
                                       ('int_walls', 'Pset_WallCommon', False),
                                       ('ext_doors', 'Pset_DoorCommon', True),
                                       ('int_doors', 'Pset_DoorCommon', False),
                                       ('windows', 'Pset_WindowCommon', True)):
        prop = st.add('IFCPROPERTYSINGLEVALUE', 'IsExternal', None, Typed('IFCBOOLEAN', external), None)
        pset = st.add('IFCPROPERTYSET', st.guid('pset:' + group), ctx['oh'], pset_name, None, (prop,))
        st.add('IFCRELDEFINESBYPROPERTIES', st.guid('defines:pset:' + group), ctx['oh'], None, None,
               props[group], pset)


def build():
    plans = [Plan(i, f) for i, f in enumerate(FLOORS)]
    counts = dict(spaces=sum(len(p.spaces) for p in plans), columns=len(COLUMNS) * len(plans),
                  windows=sum(len(p.windows) for p in plans),
                  passages=sum(len(p.doors) + len(p.passages) for p in plans))
    assert counts == EXPECTED, counts
    for stair in STAIRS:        # each stairwell space holds its stair on every storey
        for p in plans:
            s = p.spaces[str(p.index + 1) + stair['space']]
            assert s['kind'] == 'S' and all(strictly_inside(q, s['poly'], 0.09) for q in stairwell_void(stair))
    st = Step()
    ctx, building, building_lp = emit_project(st)
    props = {k: [] for k in ('ext_walls', 'int_walls', 'ext_doors', 'int_doors', 'windows')}
    storeys = [emit_storey(st, ctx, p, building_lp, props) for p in plans]
    st.add('IFCRELAGGREGATES', st.guid('aggregates:building'), ctx['oh'], None, None, building, storeys)
    emit_shared_properties(st, ctx, props)
    header = [
        'ISO-10303-21;',
        'HEADER;',
        "FILE_DESCRIPTION(('ViewDefinition [ReferenceView_V1.2, SpaceBoundary2ndLevelAddOnView]'),'2;1');",
        "FILE_NAME('sample_building.ifc','2024-01-01T00:00:00',('SiteNav'),('SiteNav'),"
        "'SiteNav tools/gen_sample_building.py','SiteNav sample building generator 1.0','');",
        "FILE_SCHEMA(('IFC4'));",
        'ENDSEC;',
        '',
        'DATA;',
    ]
    return '\n'.join(header + st.lines + ['ENDSEC;', '', 'END-ISO-10303-21;', ''])


def main():
    default = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                           'sim', 'scenes', 'sample_building.ifc')
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--out', default=default, help='output IFC path (default: %(default)s)')
    ap.add_argument('--check', action='store_true',
                    help='regenerate to a temporary file and fail if --out differs from it')
    args = ap.parse_args()
    text = build().encode('ascii')
    if args.check:
        with tempfile.NamedTemporaryFile(suffix='.ifc') as tmp:
            tmp.write(text)
            tmp.flush()
            with open(tmp.name, 'rb') as fresh:
                regenerated = fresh.read()
        try:
            with open(args.out, 'rb') as f:
                committed = f.read()
        except OSError as e:
            print('gen_sample_building: cannot read %s: %s' % (args.out, e), file=sys.stderr)
            return 1
        if committed != regenerated:
            print('gen_sample_building: %s is out of date; run tools/gen_sample_building.py' % args.out,
                  file=sys.stderr)
            return 1
        print('gen_sample_building: %s is up to date' % args.out)
        return 0
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'wb') as f:
        f.write(text)
    print('gen_sample_building: wrote %s (%d bytes)' % (args.out, len(text)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
