#!/usr/bin/python3
"""Checks sim/scenes/sample_building.ifc against the building's stated statistics.

Usage: tools/check_sample_building.py [IFC_PATH]

A small STEP reader of its own (regular expressions, nothing shared with the generator) reads the file,
composes the placement chains, builds the space footprints, and prints and asserts: entity counts, storeys
and elevations, spaces by kind and storey, doors (and the spaces each touches, from IfcRelSpaceBoundary,
cross-checked by probing the plan on both sides of the door), open passages (virtual boundaries), windows,
columns, stairs and their flights, floor areas, spatial containment, and that every space is reachable from
every other through doors, open passages and stairs. Exits with status 1 on any mismatch.
Standard library only.
"""
import math
import os
import re
import sys
from collections import Counter, defaultdict, deque

EXPECTED = {
    'storeys': 3, 'elevations': [0.0, 3.6, 7.2], 'spaces': 29, 'spaces_per_storey': [10, 10, 9],
    'kinds': {'H': 7, 'S': 6, 'R': 16}, 'doors': 55, 'exterior_doors': 5, 'open_passages': 4,
    'passages': 59, 'windows': 39, 'columns': 60, 'stairs': 4, 'flights': 8, 'floor_area': 930.0,
}

TOKEN = re.compile(r"""\s+|/\*.*?\*/|(?P<str>'(?:[^']|'')*')|(?P<ref>\#\d+)|(?P<enum>\.[A-Za-z0-9_]+\.)
                   |(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)|(?P<kw>[A-Za-z_][A-Za-z0-9_]*)
                   |(?P<p>[()=,;$*])""", re.S | re.X)


def decode(raw):
    """STEP string (without quotes) to Python text: '' and \\\\, \\X2\\..\\X0\\, \\X\\hh, \\S\\c."""
    s = raw.replace("''", "'")
    s = re.sub(r'\\X2\\((?:[0-9A-Fa-f]{4})+)\\X0\\',
               lambda m: ''.join(chr(int(m.group(1)[i:i + 4], 16)) for i in range(0, len(m.group(1)), 4)), s)
    s = re.sub(r'\\X\\([0-9A-Fa-f]{2})', lambda m: chr(int(m.group(1), 16)), s)
    s = re.sub(r'\\S\\(.)', lambda m: chr(ord(m.group(1)) + 128), s)
    return s.replace('\\\\', '\\')


class Ref(int):
    pass


def refs_in(v):
    if isinstance(v, Ref):
        yield v
    elif isinstance(v, (list, tuple)):
        for x in v:
            yield from refs_in(x)


def read_step(text):
    """Returns (header text, {id: (TYPE, args)}). Arguments: Ref, str, float, int, ('ENUM', x), None, '*',
    lists, and typed values as (TYPE, [args])."""
    head, sep, data = text.partition('DATA;')
    assert sep, 'no DATA section'
    data = data[:data.rindex('ENDSEC;')]
    toks = []
    for m in TOKEN.finditer(data):
        kind = m.lastgroup
        if kind is None:
            continue
        toks.append((kind, m.group(kind)))
    entities, i = {}, 0

    def args_at(j):
        assert toks[j] == ('p', '('), toks[j]
        out, j = [], j + 1
        while toks[j] != ('p', ')'):
            kind, val = toks[j]
            if kind == 'p' and val == '(':
                v, j = args_at(j)
            elif kind == 'kw':
                v, j = args_at(j + 1)
                v = (val.upper(), v)
            else:
                v = {'str': lambda: decode(val[1:-1]), 'ref': lambda: Ref(int(val[1:])),
                     'enum': lambda: ('ENUM', val[1:-1].upper()),
                     'num': lambda: float(val) if re.search(r'[.eE]', val) else int(val),
                     'p': lambda: None if val == '$' else '*'}[kind]()
                j += 1
            out.append(v)
            if toks[j] == ('p', ','):
                j += 1
        return out, j + 1

    while i < len(toks):
        assert toks[i][0] == 'ref' and toks[i + 1] == ('p', '=') and toks[i + 2][0] == 'kw', toks[i:i + 3]
        args, j = args_at(i + 3)
        assert toks[j] == ('p', ';'), toks[j]
        entities[int(toks[i][1][1:])] = (toks[i + 2][1].upper(), args)
        i = j + 1
    return head, entities


# ------------------------------------------------------------------------------------------------ geometry
def norm(v):
    n = math.sqrt(sum(c * c for c in v))
    return [c / n for c in v]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


class Model:
    def __init__(self, entities):
        self.e = entities
        self.by_type = defaultdict(list)
        for n, (t, _) in sorted(entities.items()):
            self.by_type[t].append(n)
        self._placements = {}

    def args(self, n):
        return self.e[n][1]

    def type(self, n):
        return self.e[n][0]

    def coords(self, n):
        return [float(c) for c in self.args(n)[0]]

    def axis(self, n):
        """IfcAxis2Placement3D/2D -> (origin, x, y, z) with orthonormalised axes."""
        t, a = self.e[n]
        o = self.coords(a[0]) + [0.0] * (3 - len(self.coords(a[0])))
        if t == 'IFCAXIS2PLACEMENT2D':
            x = (self.coords(a[1]) if a[1] is not None else [1.0, 0.0]) + [0.0]
            z = [0.0, 0.0, 1.0]
        else:
            z = norm(self.coords(a[1])) if a[1] is not None else [0.0, 0.0, 1.0]
            x = self.coords(a[2]) if a[2] is not None else [1.0, 0.0, 0.0]
        d = sum(x[i] * z[i] for i in range(3))
        x = norm([x[i] - d * z[i] for i in range(3)])
        return o, x, cross(z, x), z

    def placement(self, n):
        """World transform of an IfcLocalPlacement as a function point -> point."""
        if n is None:
            return lambda p: list(p)
        if n not in self._placements:
            rel, ax = self.args(n)[0], self.args(n)[1]
            parent = self.placement(rel)
            o, x, y, z = self.axis(ax)
            self._placements[n] = lambda p, o=o, x=x, y=y, z=z, parent=parent: parent(
                [o[i] + p[0] * x[i] + p[1] * y[i] + p[2] * z[i] for i in range(3)])
        return self._placements[n]

    def product_point(self, n, local=(0.0, 0.0, 0.0)):
        return self.placement(self.args(n)[5])(local)

    def product_dir(self, n, v):
        f = self.placement(self.args(n)[5])
        a, b = f([0.0, 0.0, 0.0]), f(v)
        return [b[i] - a[i] for i in range(3)]

    def curve_points(self, n):
        t, a = self.e[n]
        assert t == 'IFCPOLYLINE', t
        pts = [self.coords(p) for p in a[0]]
        if pts[0] == pts[-1]:
            pts = pts[:-1]
        return pts

    def profile_polygons(self, n):
        """Profile -> (outer polygon, [voids]) in the profile's own 2D coordinates."""
        t, a = self.e[n]
        if t == 'IFCRECTANGLEPROFILEDEF':
            o, x, y, _ = self.axis(a[2])
            hx, hy = a[3] / 2, a[4] / 2
            return [[o[0] + sx * hx * x[0] + sy * hy * y[0], o[1] + sx * hx * x[1] + sy * hy * y[1]]
                    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))], []
        if t == 'IFCARBITRARYCLOSEDPROFILEDEF':
            return self.curve_points(a[2]), []
        if t == 'IFCARBITRARYPROFILEDEFWITHVOIDS':
            return self.curve_points(a[2]), [self.curve_points(c) for c in a[3]]
        raise AssertionError('unsupported profile ' + t)

    def footprint(self, n):
        """World XY footprint of a product whose Body is a vertical IfcExtrudedAreaSolid: (outer, voids)."""
        shape = self.args(n)[6]
        for rep in self.args(shape)[2]:
            ra = self.args(rep)
            if ra[1] != 'Body':
                continue
            solid = ra[3][0]
            sa = self.args(solid)
            assert self.type(solid) == 'IFCEXTRUDEDAREASOLID'
            outer, voids = self.profile_polygons(sa[0])
            o, x, y, _ = self.axis(sa[1])
            to_world = self.placement(self.args(n)[5])

            def tr(poly):
                return [to_world([o[i] + p[0] * x[i] + p[1] * y[i] for i in range(3)])[:2] for p in poly]
            return tr(outer), [tr(v) for v in voids]
        raise AssertionError('no Body representation on #%d' % n)

    def curve_footprint(self, n):
        shape = self.args(n)[6]
        for rep in self.args(shape)[2]:
            ra = self.args(rep)
            if ra[1] == 'FootPrint':
                curve = self.args(ra[3][0])[0][0]
                to_world = self.placement(self.args(n)[5])
                return [to_world([p[0], p[1], 0.0])[:2] for p in self.curve_points(curve)]
        return None


def shoelace(poly):
    return abs(sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(poly, poly[1:] + poly[:1]))) / 2


def inside(p, poly):
    c = False
    for a, b in zip(poly, poly[1:] + poly[:1]):
        if (a[1] > p[1]) != (b[1] > p[1]) and p[0] < a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]):
            c = not c
    return c


# -------------------------------------------------------------------------------------------------- checks
class Checker:
    def __init__(self):
        self.failures = []

    def expect(self, what, got, want):
        ok = got == want if not isinstance(want, float) else abs(got - want) < 1e-3
        if not ok:
            self.failures.append('%s: got %r, expected %r' % (what, got, want))

    def true(self, what, cond):
        if not cond:
            self.failures.append(what)


def kind_of(name, long_name):
    text = (long_name or name or '').lower()
    if re.search(r'stair|treppe', text):
        return 'S'
    if re.search(r'corridor|flur|lobby|hallway|foyer', text):
        return 'H'
    return 'R'


def main():
    ck = Checker()
    try:
        return run(ck)
    except (AssertionError, KeyError, IndexError, TypeError, ValueError) as e:
        for f in ck.failures:
            print('FAIL: ' + f)
        print('FAIL: the file does not have the expected structure: %s: %s' % (type(e).__name__, e))
        return 1


def run(ck):
    path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'sim', 'scenes', 'sample_building.ifc')
    with open(path, 'rb') as f:
        raw = f.read()
    ck.true('file is not 7-bit ASCII', all(b < 128 for b in raw))
    head, ents = read_step(raw.decode('ascii', 'replace'))
    dangling = sorted({r for _, a in ents.values() for r in refs_in(a) if r not in ents})
    if dangling:
        print('FAIL: references to missing entities: %s' % ', '.join('#%d' % r for r in dangling[:10]))
        return 1
    m = Model(ents)
    ck.true("FILE_SCHEMA is not ('IFC4')", re.search(r"FILE_SCHEMA\s*\(\s*\(\s*'IFC4'\s*\)\s*\)", head))
    print('file: %s (%d bytes, %d entities)' % (path, len(raw), len(ents)))

    # Units and GlobalIds.
    length = [n for n in m.by_type['IFCSIUNIT'] if m.args(n)[1] == ('ENUM', 'LENGTHUNIT')]
    project = m.by_type['IFCPROJECT']
    ua = m.args(m.args(project[0])[8])[0]
    lu = [n for n in ua if n in length]
    ck.true('length unit is not METRE without prefix',
            len(lu) == 1 and m.args(lu[0])[2] is None and m.args(lu[0])[3] == ('ENUM', 'METRE'))
    guids = [a[0] for t, a in ents.values() if a and isinstance(a[0], str) and t.startswith('IFC')
             and len(a) > 1 and isinstance(a[1], Ref) and m.type(a[1]) == 'IFCOWNERHISTORY']
    ck.true('GlobalIds are not unique', len(guids) == len(set(guids)))
    ck.true('a GlobalId is not 22 IFC base64 characters',
            all(re.fullmatch(r'[0-3][0-9A-Za-z_$]{21}', g) for g in guids))
    print('length unit: METRE (no prefix); %d rooted objects with unique GlobalIds' % len(guids))

    # Spatial structure.
    agg = {}
    for n in m.by_type['IFCRELAGGREGATES']:
        a = m.args(n)
        agg.setdefault(a[4], []).extend(a[5])
    site, = agg[project[0]]
    building, = agg[site]
    ck.expect('project/site/building types', (m.type(site), m.type(building)), ('IFCSITE', 'IFCBUILDING'))
    storeys = sorted(agg[building], key=lambda s: m.args(s)[9])
    ck.expect('storeys', len(storeys), EXPECTED['storeys'])
    elevations = [round(m.args(s)[9], 3) for s in storeys]
    ck.expect('storey elevations', elevations, EXPECTED['elevations'])
    for s in storeys:
        ck.expect('storey %s placement z' % m.args(s)[2], round(m.product_point(s)[2], 3), m.args(s)[9])

    contained = {}
    for n in m.by_type['IFCRELCONTAINEDINSPATIALSTRUCTURE']:
        a = m.args(n)
        ck.true('elements contained in a %s' % m.type(a[5]), m.type(a[5]) == 'IFCBUILDINGSTOREY')
        for el in a[4]:
            contained[el] = a[5]
    for t in ('IFCDOOR', 'IFCWINDOW', 'IFCCOLUMN', 'IFCWALL', 'IFCWALLSTANDARDCASE', 'IFCSTAIR'):
        ck.true('a %s is not contained in a storey' % t, all(n in contained for n in m.by_type[t]))

    # Spaces, footprints, kinds.
    spaces = {}
    for level, s in enumerate(storeys):
        for sp in agg.get(s, []):
            a = m.args(sp)
            outer, _ = m.footprint(sp)
            spaces[sp] = dict(level=level, name=a[2], long_name=a[7], poly=outer,
                              kind=kind_of(a[2], a[7]), area=shoelace(outer))
    ck.expect('IfcSpace count', len(m.by_type['IFCSPACE']), EXPECTED['spaces'])
    ck.expect('aggregated spaces', len(spaces), EXPECTED['spaces'])
    per_storey = [sum(1 for v in spaces.values() if v['level'] == i) for i in range(len(storeys))]
    ck.expect('spaces per storey', per_storey, EXPECTED['spaces_per_storey'])
    kinds = Counter(v['kind'] for v in spaces.values())
    ck.expect('spaces by kind', dict(kinds), EXPECTED['kinds'])
    ck.true('space names are not unique', len({v['name'] for v in spaces.values()}) == len(spaces))
    ck.true('no LongName decodes to K\u00fcche', any(v['long_name'] == 'K\u00fcche' for v in spaces.values()))
    ck.true('space placements are all identity-oriented', sum(
        1 for sp in spaces if abs(m.product_dir(sp, [1, 0, 0])[0] - 1) > 1e-6) >= 3)
    ck.true('no L-shaped (polyline) space', any(len(v['poly']) > 4 for v in spaces.values()))

    def space_at(level, p):
        hits = [sp for sp, v in spaces.items() if v['level'] == level and inside(p, v['poly'])]
        return hits

    # Floor areas: union of footprints sampled on a 0.25 m grid (cell centres never lie on the 0.5 m
    # boundaries), overlaps must be zero; slab outline areas by the shoelace formula.
    slabs = defaultdict(list)
    for n in m.by_type['IFCSLAB']:
        if n in contained:
            slabs[storeys.index(contained[n])].append(n)
    areas = []
    for level in range(len(storeys)):
        polys = [v['poly'] for v in spaces.values() if v['level'] == level]
        xs = [p[0] for q in polys for p in q]
        ys = [p[1] for q in polys for p in q]
        covered = overlap = 0
        boxes = [(min(p[0] for p in q), max(p[0] for p in q), min(p[1] for p in q), max(p[1] for p in q), q)
                 for q in polys]
        gx = math.floor(min(xs) * 4)
        while gx < max(xs) * 4:
            x = (gx + 0.5) / 4
            gy = math.floor(min(ys) * 4)
            col = [b for b in boxes if b[0] < x < b[1]]
            while gy < max(ys) * 4:
                y = (gy + 0.5) / 4
                k = sum(1 for b in col if b[2] < y < b[3] and inside((x, y), b[4]))
                covered += k > 0
                overlap += k > 1
                gy += 1
            gx += 1
        union = covered / 16.0
        floor_slab = [n for n in slabs[level] if m.args(n)[8] in (('ENUM', 'FLOOR'), ('ENUM', 'BASESLAB'))]
        ck.expect('storey %d floor slabs' % level, len(floor_slab), 1)
        outer, voids = m.footprint(floor_slab[0])
        gross, net = shoelace(outer), shoelace(outer) - sum(shoelace(v) for v in voids)
        ck.expect('storey %d union of space footprints' % level, union, EXPECTED['floor_area'])
        ck.expect('storey %d overlapping space area' % level, overlap, 0)
        ck.expect('storey %d slab outline area' % level, gross, EXPECTED['floor_area'])
        ck.expect('storey %d slab voids' % level, len(voids), 0 if level == 0 else 2)
        areas.append((union, gross, net))

    # Space boundaries.
    boundaries = defaultdict(list)     # element -> [(space, physical/virtual, internal/external)]
    for n in m.by_type['IFCRELSPACEBOUNDARY']:
        a = m.args(n)
        boundaries[a[5]].append((a[4], a[7][1], a[8][1]))
    by_el_type = Counter(m.type(el) for el, bs in boundaries.items() for _ in bs)

    # Doors: boundaries to 1 (exterior) or 2 spaces, host wall through fills/voids, geometric probes.
    fills = {m.args(n)[5]: m.args(n)[4] for n in m.by_type['IFCRELFILLSELEMENT']}
    voids_rel = {m.args(n)[5]: m.args(n)[4] for n in m.by_type['IFCRELVOIDSELEMENT']}
    edges, door_stats = [], Counter()
    for d in m.by_type['IFCDOOR']:
        a = m.args(d)
        level = storeys.index(contained[d])
        ck.true('door #%d has no OverallWidth/OverallHeight' % d, a[8] > 1.5 and 0.5 < a[9] < 3)
        host = voids_rel.get(fills.get(d))
        ck.true('door #%d does not fill an opening of a wall' % d,
                host is not None and m.type(host) in ('IFCWALL', 'IFCWALLSTANDARDCASE'))
        bs = boundaries.get(d, [])
        sps = sorted({b[0] for b in bs})
        ck.true('door #%d touches %d spaces' % (d, len(sps)), len(sps) in (1, 2) and len(bs) == len(sps))
        ck.true('door #%d boundary spaces are not on its storey' % d,
                all(spaces[s]['level'] == level for s in sps))
        centre = m.product_point(d, [a[9] / 2, 0.0, 0.0])
        normal = m.product_dir(d, [0.0, 1.0, 0.0])
        probe = set()
        for sign in (1, -1):
            probe.update(space_at(level, (centre[0] + sign * 0.5 * normal[0], centre[1] + sign * 0.5 * normal[1])))
        ck.true('door #%d: boundaries %s but the plan beside it has %s' % (
            d, [spaces[s]['name'] for s in sps], sorted(spaces[s]['name'] for s in probe)), probe == set(sps))
        exterior = len(sps) == 1
        ck.true('exterior door #%d is not marked EXTERNAL' % d, not exterior or bs[0][2] == 'EXTERNAL')
        door_stats['exterior' if exterior else 'interior'] += 1
        door_stats[level] += 1
        if len(sps) == 2:
            edges.append((sps[0], sps[1], 'door'))
    ck.expect('doors', len(m.by_type['IFCDOOR']), EXPECTED['doors'])
    ck.expect('exterior doors', door_stats['exterior'], EXPECTED['exterior_doors'])

    # Open passages: virtual boundaries grouped by their IfcVirtualElement.
    passages = Counter()
    for el, bs in boundaries.items():
        if any(b[1] == 'VIRTUAL' for b in bs):
            ck.true('virtual boundary on a %s' % m.type(el), m.type(el) == 'IFCVIRTUALELEMENT')
            sps = sorted({b[0] for b in bs})
            ck.true('open passage #%d joins %d spaces' % (el, len(sps)), len(sps) == 2)
            edges.append((sps[0], sps[1], 'open'))
            passages[spaces[sps[0]]['level']] += 1
    ck.expect('open passages', sum(passages.values()), EXPECTED['open_passages'])
    ck.expect('passages (doors + open passages)', len(m.by_type['IFCDOOR']) + sum(passages.values()),
              EXPECTED['passages'])

    # Windows and columns: each inside exactly one space of its storey.
    per_level = defaultdict(Counter)
    for t, key in (('IFCWINDOW', 'windows'), ('IFCCOLUMN', 'columns')):
        for n in m.by_type[t]:
            level = storeys.index(contained[n])
            per_level[level][key] += 1
            a = m.args(n)
            p = m.product_point(n, [a[9] / 2, 0.0, 0.0]) if t == 'IFCWINDOW' else m.product_point(n)
            ck.true('%s #%d lies in %d spaces' % (t, n, len(space_at(level, p))), len(space_at(level, p)) == 1)
            if t == 'IFCWINDOW':
                host = voids_rel.get(fills.get(n))
                ck.true('window #%d does not fill an opening of a wall' % n, host is not None)
    ck.expect('windows', len(m.by_type['IFCWINDOW']), EXPECTED['windows'])
    ck.expect('columns', len(m.by_type['IFCCOLUMN']), EXPECTED['columns'])

    # Stairs: two flights each, footprint inside a staircase space on its storey and the one above.
    flights = 0
    for st in m.by_type['IFCSTAIR']:
        parts = agg.get(st, [])
        nf = sum(1 for p in parts if m.type(p) == 'IFCSTAIRFLIGHT')
        flights += nf
        ck.expect('flights of stair #%d' % st, nf, 2)
        ck.true('a stair flight of #%d is contained in a storey' % st, all(p not in contained for p in parts))
        level = storeys.index(contained[st])
        fp = m.curve_footprint(st)
        joined = []
        for lv in (level, level + 1):
            hits = set.intersection(*[set(space_at(lv, p)) for p in fp]) if lv < len(storeys) else set()
            ck.true('stair #%d is not inside one staircase space on storey %d' % (st, lv),
                    len(hits) == 1 and spaces[next(iter(hits))]['kind'] == 'S')
            joined += sorted(hits)
        for p in parts:
            origin = m.product_point(p)
            ck.true('flight/landing #%d outside the stairwell' % p,
                    any(inside(origin[:2], spaces[j]['poly']) for j in joined))
        if len(joined) == 2:
            edges.append((joined[0], joined[1], 'stair'))
    ck.expect('stairs', len(m.by_type['IFCSTAIR']), EXPECTED['stairs'])
    ck.expect('stair flights', flights, EXPECTED['flights'])

    # Reachability over doors, open passages and stairs.
    graph = defaultdict(set)
    for a, b, _ in edges:
        graph[a].add(b)
        graph[b].add(a)
    start = min(spaces, key=lambda s: spaces[s]['name'])
    seen, todo = {start}, deque([start])
    while todo:
        for nb in graph[todo.popleft()]:
            if nb not in seen:
                seen.add(nb)
                todo.append(nb)
    unreached = sorted(spaces[s]['name'] for s in spaces if s not in seen)
    ck.true('spaces not reachable from %s: %s' % (spaces[start]['name'], unreached), not unreached)

    # Report.
    print('entities: ' + ', '.join('%s %d' % (t[3:], len(m.by_type[t])) for t in (
        'IFCBUILDINGSTOREY', 'IFCSPACE', 'IFCDOOR', 'IFCWINDOW', 'IFCCOLUMN', 'IFCWALL', 'IFCWALLSTANDARDCASE',
        'IFCSLAB', 'IFCSTAIR', 'IFCSTAIRFLIGHT', 'IFCOPENINGELEMENT', 'IFCVIRTUALELEMENT',
        'IFCRELSPACEBOUNDARY')))
    print('space boundaries by element: ' + ', '.join('%s %d' % (t[3:], c) for t, c in sorted(by_el_type.items())))
    print('%-8s %6s %6s %5s %5s %5s %5s %5s %5s %5s %4s %9s %9s %9s' % (
        'storey', 'elev', 'spaces', 'H', 'S', 'R', 'doors', 'open', 'wind', 'cols', 'st', 'union m2',
        'slab m2', 'net m2'))
    for level, s in enumerate(storeys):
        k = Counter(v['kind'] for v in spaces.values() if v['level'] == level)
        print('%-8s %6.2f %6d %5d %5d %5d %5d %5d %5d %5d %4d %9.2f %9.2f %9.2f' % (
            m.args(s)[2], m.args(s)[9], per_storey[level], k['H'], k['S'], k['R'], door_stats[level],
            passages[level], per_level[level]['windows'], per_level[level]['columns'],
            sum(1 for st in m.by_type['IFCSTAIR'] if contained[st] == s), *areas[level]))
    print('spaces: %d (H %d, S %d, R %d)' % (len(spaces), kinds['H'], kinds['S'], kinds['R']))
    for level in range(len(storeys)):
        print('  storey %d: %s' % (level, ', '.join('%s %s (%s, %.1f m2)' % (
            v['kind'], v['name'], v['long_name'], v['area'])
            for v in sorted(spaces.values(), key=lambda v: v['name']) if v['level'] == level)))
    print('doors: %d (%d interior joining 2 spaces, %d exterior with 1 space); open passages: %d; '
          'passages: %d' % (len(m.by_type['IFCDOOR']), door_stats['interior'], door_stats['exterior'],
                            sum(passages.values()), len(m.by_type['IFCDOOR']) + sum(passages.values())))
    print('stairs: %d with %d flights; vertical links: %s' % (
        len(m.by_type['IFCSTAIR']), flights,
        ', '.join('%s-%s' % (spaces[a]['name'], spaces[b]['name']) for a, b, t in edges if t == 'stair')))
    print('windows: %d, columns: %d' % (len(m.by_type['IFCWINDOW']), len(m.by_type['IFCCOLUMN'])))
    print('reachability: %d of %d spaces reachable from %s over %d edges' % (
        len(seen), len(spaces), spaces[start]['name'], len(edges)))
    if ck.failures:
        for f in ck.failures:
            print('FAIL: ' + f)
        print('check_sample_building: %d check(s) failed' % len(ck.failures))
        return 1
    print('check_sample_building: all checks passed')
    return 0


if __name__ == '__main__':
    sys.exit(main())
