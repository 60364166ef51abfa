//! From a [`RoadGraph`] to directed segments, their turns and the largest strongly connected
//! component (the module docs of [`super`] give the rules).

use super::tags::{RoadClass, RoadWay};
use crate::error::MdpError;

/// Number of actions: the turn classes of [`TURN_NAMES`].
pub const ACTIONS: usize = 8;

/// The turn classes, by action index.
pub const TURN_NAMES: [&str; ACTIONS] = [
    "u-turn",
    "sharp left",
    "left",
    "slight left",
    "straight",
    "slight right",
    "right",
    "sharp right",
];

/// The centre of each turn class, degrees (left turns positive). The classes are ordered
/// around the circle, so a class's neighbours are its index +- 1 (mod 8).
pub const TURN_CENTRES: [f64; ACTIONS] = [180.0, 145.0, 90.0, 40.0, 0.0, -40.0, -90.0, -145.0];

/// Marks a turn class without an exit in [`RoadNetwork::next`].
pub const NO_EXIT: u32 = u32::MAX;

/// A road graph: nodes with planar coordinates and the drivable ways between them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RoadGraph {
    /// Node positions `[x, y]` in metres (x east, y north).
    pub nodes: Vec<[f64; 2]>,
    /// The drivable ways.
    pub ways: Vec<RoadWay>,
}

/// The turn class of a signed turn angle in degrees (left positive, in [-180, 180]):
///
/// | class | name | angle |
/// |---|---|---|
/// | 4 | straight | \|a\| <= 20 |
/// | 3 / 5 | slight left / right | 20 < \|a\| <= 60 |
/// | 2 / 6 | left / right | 60 < \|a\| <= 120 |
/// | 1 / 7 | sharp left / right | 120 < \|a\| <= 170 |
/// | 0 | u-turn | \|a\| > 170 |
pub fn turn_class(angle: f64) -> usize {
    let m = angle.abs();
    let left = angle > 0.0;
    match m {
        m if m <= 20.0 => 4,
        m if m <= 60.0 => pick(left, 3, 5),
        m if m <= 120.0 => pick(left, 2, 6),
        m if m <= 170.0 => pick(left, 1, 7),
        _ => 0,
    }
}

fn pick(left: bool, l: usize, r: usize) -> usize {
    if left {
        l
    } else {
        r
    }
}

/// `a` wrapped into (-180, 180] degrees.
fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(360.0);
    if w > 180.0 {
        w - 360.0
    } else {
        w
    }
}

/// How the network was built, for the generator's summary.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NetworkStats {
    /// Ways read (after dropping those with fewer than two distinct nodes).
    pub ways: usize,
    /// Undirected segments: the ways split at junctions.
    pub segments: usize,
    /// Directed segments before keeping the largest strongly connected component.
    pub directed: usize,
    /// Directed segments dropped because they lie outside that component.
    pub dropped: usize,
    /// Kept dead ends, where the U-turn is the only exit.
    pub dead_ends: usize,
    /// Exits moved to a neighbouring turn class because theirs was taken.
    pub shifted: usize,
    /// Exits lost because a junction had more than 8 (every class taken).
    pub discarded: usize,
}

/// Directed road segments (the states) with their attributes and turns.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadNetwork {
    /// Road class of each state.
    pub class: Vec<RoadClass>,
    /// Speed limit, km/h.
    pub maxspeed: Vec<f64>,
    /// Lanes in the direction of travel.
    pub lanes: Vec<f64>,
    /// Length along the way, metres.
    pub length: Vec<f64>,
    /// `[x0, y0, x1, y1]`: start and end point, metres.
    pub geometry: Vec<[f64; 4]>,
    /// The point halfway along the segment, metres.
    pub midpoint: Vec<[f64; 2]>,
    /// `next[s][a]`: the state that turn class `a` leads to, or [`NO_EXIT`].
    pub next: Vec<[u32; ACTIONS]>,
    /// How it was built.
    pub stats: NetworkStats,
}

/// A way split at its junctions: `way.nodes[lo..=hi]`.
struct Piece {
    way: u32,
    lo: u32,
    hi: u32,
    length: f64,
    /// Heading (radians) of the first and of the last stretch, in node order.
    start_heading: f64,
    end_heading: f64,
}

impl RoadNetwork {
    /// Splits the ways into directed segments and their turns, and keeps the largest strongly
    /// connected component. Errors on node indices out of range, non-finite coordinates and a
    /// graph whose largest component has fewer than two directed segments.
    pub fn build(graph: RoadGraph) -> Result<Self, MdpError> {
        let RoadGraph { nodes, mut ways } = graph;
        if let Some(i) = nodes.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(MdpError::invalid(format!(
                "road node {i} has non-finite coordinates"
            )));
        }
        for (w, way) in ways.iter_mut().enumerate() {
            if let Some(&n) = way.nodes.iter().find(|&&n| n as usize >= nodes.len()) {
                return Err(MdpError::invalid(format!(
                    "way {w} refers to node {n}, but there are {} nodes",
                    nodes.len()
                )));
            }
            way.nodes.dedup();
        }
        ways.retain(|w| w.nodes.len() >= 2);
        // A node is a junction where it occurs twice or more (in two ways, or twice in one:
        // a loop); way ends always split.
        let mut count = vec![0u8; nodes.len()];
        for way in &ways {
            for &n in &way.nodes {
                count[n as usize] = count[n as usize].saturating_add(1);
            }
        }
        let mut pieces = Vec::new();
        for (w, way) in ways.iter().enumerate() {
            let mut lo = 0;
            for i in 1..way.nodes.len() {
                if i == way.nodes.len() - 1 || count[way.nodes[i] as usize] >= 2 {
                    pieces.push(piece(&nodes, way, w as u32, lo, i));
                    lo = i;
                }
            }
        }
        // Directed segments: (piece, reversed), forward first.
        let mut dirs: Vec<(u32, bool)> = Vec::new();
        for (p, pc) in pieces.iter().enumerate() {
            let d = ways[pc.way as usize].direction;
            if d.forward() {
                dirs.push((p as u32, false));
            }
            if d.backward() {
                dirs.push((p as u32, true));
            }
        }
        if dirs.len() > u32::MAX as usize - 1 {
            return Err(MdpError::invalid("more than 2^32 directed road segments"));
        }
        let ends = |&(p, rev): &(u32, bool)| {
            let pc = &pieces[p as usize];
            let way = &ways[pc.way as usize].nodes;
            let (a, b) = (way[pc.lo as usize], way[pc.hi as usize]);
            if rev {
                (b, a)
            } else {
                (a, b)
            }
        };
        let headings = |&(p, rev): &(u32, bool)| {
            let pc = &pieces[p as usize];
            if rev {
                (
                    pc.end_heading + std::f64::consts::PI,
                    pc.start_heading + std::f64::consts::PI,
                )
            } else {
                (pc.start_heading, pc.end_heading)
            }
        };
        // Directed segments by start node (CSR).
        let mut offsets = vec![0u32; nodes.len() + 1];
        for d in &dirs {
            offsets[ends(d).0 as usize + 1] += 1;
        }
        for i in 0..nodes.len() {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut leaving = vec![0u32; dirs.len()];
        for (i, d) in dirs.iter().enumerate() {
            let f = &mut fill[ends(d).0 as usize];
            leaving[*f as usize] = i as u32;
            *f += 1;
        }
        let mut stats = NetworkStats {
            ways: ways.len(),
            segments: pieces.len(),
            directed: dirs.len(),
            ..NetworkStats::default()
        };
        let mut next = vec![[NO_EXIT; ACTIONS]; dirs.len()];
        let mut exits: Vec<(f64, f64, usize, u32)> = Vec::new();
        for (i, d) in dirs.iter().enumerate() {
            let to = ends(d).1 as usize;
            let out = &leaving[offsets[to] as usize..offsets[to + 1] as usize];
            let is_reverse = |e: u32| {
                let o = dirs[e as usize];
                o.0 == d.0 && o.1 != d.1
            };
            if out.len() == 1 && is_reverse(out[0]) {
                // A dead end: turning round is the only way on.
                next[i][0] = out[0];
                continue;
            }
            let heading_out = headings(d).1;
            exits.clear();
            for &e in out.iter().filter(|&&e| !is_reverse(e)) {
                let angle = wrap((headings(&dirs[e as usize]).0 - heading_out).to_degrees());
                let class = turn_class(angle);
                let off = wrap(angle - TURN_CENTRES[class]);
                exits.push((off.abs(), off, class, e));
            }
            // The exit nearest its class centre keeps the class; a later one moves to the
            // nearest free class, first on the side its angle leans to.
            exits.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.3.cmp(&b.3)));
            for &(_, off, class, e) in &exits {
                // Index + 1 is one class further right: lean right (off < 0) tries +1 first.
                let toward = if off < 0.0 { 1 } else { ACTIONS - 1 };
                let away = ACTIONS - toward;
                let free = std::iter::once(class)
                    .chain((1..=ACTIONS / 2).flat_map(|k| {
                        [(class + k * toward) % ACTIONS, (class + k * away) % ACTIONS]
                    }))
                    .find(|&c| next[i][c] == NO_EXIT);
                match free {
                    Some(c) => {
                        if c != class {
                            stats.shifted += 1;
                        }
                        next[i][c] = e;
                    }
                    None => stats.discarded += 1,
                }
            }
        }
        let keep = largest_scc(&next);
        let mut index = vec![NO_EXIT; dirs.len()];
        let mut kept = 0u32;
        for (i, &k) in keep.iter().enumerate() {
            if k {
                index[i] = kept;
                kept += 1;
            }
        }
        if kept < 2 {
            return Err(MdpError::invalid(
                "the road graph has no two directed segments that reach each other: \
                 nothing to drive on",
            ));
        }
        stats.dropped = dirs.len() - kept as usize;
        let reversal = |i: usize, e: u32| {
            e != NO_EXIT && dirs[e as usize].0 == dirs[i].0 && dirs[e as usize].1 != dirs[i].1
        };
        stats.dead_ends = (0..dirs.len())
            .filter(|&i| keep[i] && reversal(i, next[i][0]))
            .count();
        let n = kept as usize;
        let mut net = RoadNetwork {
            class: Vec::with_capacity(n),
            maxspeed: Vec::with_capacity(n),
            lanes: Vec::with_capacity(n),
            length: Vec::with_capacity(n),
            geometry: Vec::with_capacity(n),
            midpoint: Vec::with_capacity(n),
            next: Vec::with_capacity(n),
            stats,
        };
        for (i, d) in dirs.iter().enumerate().filter(|(i, _)| keep[*i]) {
            let pc = &pieces[d.0 as usize];
            let way = &ways[pc.way as usize];
            let (from, to) = ends(d);
            let (a, b) = (nodes[from as usize], nodes[to as usize]);
            net.class.push(way.class);
            net.maxspeed.push(way.maxspeed);
            net.lanes.push(if d.1 {
                way.lanes_backward
            } else {
                way.lanes_forward
            });
            net.length.push(pc.length);
            net.geometry.push([a[0], a[1], b[0], b[1]]);
            let line = &way.nodes[pc.lo as usize..=pc.hi as usize];
            net.midpoint.push(halfway(&nodes, line, pc.length));
            net.next.push(next[i].map(|e| {
                if e == NO_EXIT {
                    NO_EXIT
                } else {
                    index[e as usize]
                }
            }));
        }
        Ok(net)
    }

    /// Number of states (directed segments).
    pub fn states(&self) -> usize {
        self.class.len()
    }

    /// The turn classes available in state `s` and where they lead.
    pub fn exits(&self, s: usize) -> impl Iterator<Item = (usize, u32)> + '_ {
        self.next[s]
            .iter()
            .enumerate()
            .filter(|(_, &n)| n != NO_EXIT)
            .map(|(a, &n)| (a, n))
    }
}

/// The piece `way.nodes[lo..=hi]` of way `w`, with its length and end headings.
fn piece(nodes: &[[f64; 2]], way: &RoadWay, w: u32, lo: usize, hi: usize) -> Piece {
    let pts: Vec<[f64; 2]> = way.nodes[lo..=hi]
        .iter()
        .map(|&n| nodes[n as usize])
        .collect();
    let length = pts
        .windows(2)
        .map(|p| (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1]))
        .sum();
    // The first and last stretch of non-zero length; a piece whose points all coincide
    // heads east (its turns are then arbitrary but well defined).
    let heading = |a: [f64; 2], b: [f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
    let moved = |a: &[f64; 2], b: &[f64; 2]| a != b;
    let start_heading = pts
        .iter()
        .skip(1)
        .find(|p| moved(p, &pts[0]))
        .map_or(0.0, |p| heading(pts[0], *p));
    let last = pts[pts.len() - 1];
    let end_heading = pts
        .iter()
        .rev()
        .skip(1)
        .find(|p| moved(p, &last))
        .map_or(0.0, |p| heading(*p, last));
    Piece {
        way: w,
        lo: lo as u32,
        hi: hi as u32,
        length,
        start_heading,
        end_heading,
    }
}

/// The point halfway along the polyline `line` of total `length`.
fn halfway(nodes: &[[f64; 2]], line: &[u32], length: f64) -> [f64; 2] {
    let mut left = length / 2.0;
    for w in line.windows(2) {
        let (a, b) = (nodes[w[0] as usize], nodes[w[1] as usize]);
        let d = (b[0] - a[0]).hypot(b[1] - a[1]);
        if d > 0.0 && left <= d {
            let t = left / d;
            return [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        }
        left -= d;
    }
    nodes[line[line.len() - 1] as usize]
}

/// Which vertices of the graph `next` lie in its largest strongly connected component (the
/// first found among equally large ones), by an iterative Tarjan search (no recursion, so that a
/// million segments do not overflow the stack).
pub(crate) fn largest_scc(next: &[[u32; ACTIONS]]) -> Vec<bool> {
    let n = next.len();
    const NONE: u32 = u32::MAX;
    let mut index = vec![NONE; n];
    let mut low = vec![0u32; n];
    let mut on_stack = vec![false; n];
    let mut comp = vec![NONE; n];
    let mut stack: Vec<u32> = Vec::new();
    let mut call: Vec<(u32, usize)> = Vec::new();
    let (mut counter, mut comps) = (0u32, 0u32);
    let (mut best, mut best_size) = (NONE, 0usize);
    for root in 0..n {
        if index[root] != NONE {
            continue;
        }
        index[root] = counter;
        low[root] = counter;
        counter += 1;
        stack.push(root as u32);
        on_stack[root] = true;
        call.push((root as u32, 0));
        while let Some(top) = call.last_mut() {
            let v = top.0 as usize;
            if top.1 < ACTIONS {
                let w = next[v][top.1];
                top.1 += 1;
                if w == NO_EXIT {
                    continue;
                }
                let wu = w as usize;
                if index[wu] == NONE {
                    index[wu] = counter;
                    low[wu] = counter;
                    counter += 1;
                    stack.push(w);
                    on_stack[wu] = true;
                    call.push((w, 0));
                } else if on_stack[wu] {
                    low[v] = low[v].min(index[wu]);
                }
                continue;
            }
            call.pop();
            if let Some(parent) = call.last() {
                let p = parent.0 as usize;
                low[p] = low[p].min(low[v]);
            }
            if low[v] == index[v] {
                let mut size = 0;
                loop {
                    let w = stack.pop().expect("v is on the stack") as usize;
                    on_stack[w] = false;
                    comp[w] = comps;
                    size += 1;
                    if w == v {
                        break;
                    }
                }
                if size > best_size {
                    (best, best_size) = (comps, size);
                }
                comps += 1;
            }
        }
    }
    comp.iter().map(|&c| c == best).collect()
}
