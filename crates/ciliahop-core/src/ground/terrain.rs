//! Terrain: a height field z = H(x) in the surface frame, the upper envelope of a ground polyline
//! (level beyond its end points) and circular rock caps, with friction patches (docs/model.md,
//! "Terrain"). It is cut into pieces, each one line or one circular arc with one μ0, so that a
//! contact law sees a smooth curve within a piece and a boundary as an event. Lookups are binary
//! searches over the piece boundaries: O(log n).

/// A circular cap: the part of the circle of radius `radius_m` centred at
/// (x_m, G(x_m) + height_m − radius_m) above the ground G; 0 < height_m < radius_m, so that its
/// feet meet the ground at an angle below 90°.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rock {
    pub x_m: f64,
    pub radius_m: f64,
    pub height_m: f64,
}

/// The tip friction μ0 for anchors with x in [x_from_m, x_to_m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrictionPatch {
    pub x_from_m: f64,
    pub x_to_m: f64,
    pub mu0: f64,
}

/// What a terrain is made of (the Python front composes steps, roughness and sampled rocks into
/// these three lists).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TerrainSpec {
    /// Ground polyline [x, z] with strictly increasing x; empty: z = 0.
    pub points_m: Vec<[f64; 2]>,
    pub rocks: Vec<Rock>,
    pub friction_patches: Vec<FrictionPatch>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// z = z0 + slope (x − x0).
    Line { x0_m: f64, z0_m: f64, slope: f64 },
    /// The upper half of a circle.
    Arc { cx_m: f64, cz_m: f64, radius_m: f64 },
}

/// Where an arc is continued by its tangent line: beyond this fraction of its radius from the
/// centre (an integrator that overshoots a piece's end slightly must still see a smooth curve).
const ARC_CONTINUATION: f64 = 0.999;

impl Shape {
    fn arc_dx(cx_m: f64, radius_m: f64, x_m: f64) -> (f64, f64) {
        let limit = ARC_CONTINUATION * radius_m;
        let dx = x_m - cx_m;
        (dx.clamp(-limit, limit), dx)
    }

    #[inline]
    pub fn height_m(&self, x_m: f64) -> f64 {
        match *self {
            Shape::Line { x0_m, z0_m, slope } => z0_m + slope * (x_m - x0_m),
            Shape::Arc { cx_m, cz_m, radius_m } => {
                let (dc, dx) = Self::arc_dx(cx_m, radius_m, x_m);
                let root = (radius_m * radius_m - dc * dc).sqrt();
                cz_m + root - dc / root * (dx - dc)
            }
        }
    }

    /// dz/dx.
    #[inline]
    pub fn slope(&self, x_m: f64) -> f64 {
        match *self {
            Shape::Line { slope, .. } => slope,
            Shape::Arc { cx_m, radius_m, .. } => {
                let (dc, _) = Self::arc_dx(cx_m, radius_m, x_m);
                -dc / (radius_m * radius_m - dc * dc).sqrt()
            }
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    pub x_from_m: f64,
    pub x_to_m: f64,
    pub shape: Shape,
    /// μ0 of a friction patch; NaN: the cilium's own.
    pub mu0: f64,
}

impl Piece {
    #[inline]
    pub fn height_m(&self, x_m: f64) -> f64 {
        self.shape.height_m(x_m)
    }

    #[inline]
    pub fn slope(&self, x_m: f64) -> f64 {
        self.shape.slope(x_m)
    }

    /// Unit tangent toward +x.
    #[inline]
    pub fn tangent(&self, x_m: f64) -> [f64; 2] {
        unit_tangent(self.slope(x_m))
    }

    /// Outward unit normal.
    #[inline]
    pub fn normal(&self, x_m: f64) -> [f64; 2] {
        let [tx, tz] = self.tangent(x_m);
        [-tz, tx]
    }

    /// The point of this piece (within its bounds) nearest to p, and its distance.
    fn nearest(&self, p: [f64; 2]) -> ([f64; 2], f64) {
        let clamp = |x: f64| x.clamp(self.x_from_m, self.x_to_m);
        let q = match self.shape {
            Shape::Line { slope, .. } => {
                let at = |x: f64| [x, self.height_m(x)];
                if !(self.x_from_m.is_finite() || self.x_to_m.is_finite()) || slope == 0.0 {
                    at(clamp(p[0]))
                } else {
                    let a = at(if self.x_from_m.is_finite() { self.x_from_m } else { self.x_to_m });
                    let u = (p[0] - a[0] + slope * (p[1] - a[1])) / (1.0 + slope * slope);
                    at(clamp(a[0] + u))
                }
            }
            Shape::Arc { cx_m, cz_m, radius_m } => {
                let (dx, dz) = (p[0] - cx_m, p[1] - cz_m);
                let d = dx.hypot(dz);
                // The ray from the centre through p, when it hits the upper half within bounds.
                let x = if d > 0.0 && dz >= 0.0 { cx_m + radius_m * dx / d } else { f64::NAN };
                if x >= self.x_from_m && x <= self.x_to_m {
                    [x, cz_m + radius_m * dz / d]
                } else {
                    let (a, b) =
                        ([self.x_from_m, self.height_m(self.x_from_m)], [self.x_to_m, self.height_m(self.x_to_m)]);
                    if dist(a, p) <= dist(b, p) {
                        a
                    } else {
                        b
                    }
                }
            }
        };
        (q, dist(q, p))
    }
}

/// (1, s)/√(1 + s²): the unit tangent of a curve of slope s, toward +x.
#[inline]
pub fn unit_tangent(slope: f64) -> [f64; 2] {
    if slope == 0.0 {
        return [1.0, 0.0];
    }
    let c = 1.0 / (1.0 + slope * slope).sqrt();
    [c, slope * c]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// How deep a point is below the terrain: the distance to the nearest surface point, that point,
/// and the unit direction that pushes the point out (toward the surface point).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Penetration {
    pub depth_m: f64,
    pub surface_point_m: [f64; 2],
    pub push: [f64; 2],
}

#[derive(Clone, Debug, PartialEq)]
pub struct Terrain {
    friction_patches: Vec<FrictionPatch>,
    pieces: Vec<Piece>,
    /// x_from of pieces 1.. (piece k is [starts[k−1], starts[k])).
    starts: Vec<f64>,
    /// A uniform grid over the boundaries: `grid[b]` pieces start at or before the grid's
    /// b-th node, so a lookup is one bucket and a short scan (O(1) for even pieces).
    grid: Vec<u32>,
    grid_x0_m: f64,
    grid_per_m: f64,
    /// Convex corners of the envelope, by x.
    peaks: Vec<[f64; 2]>,
    /// The largest |slope| of a line piece and the smallest arc radius: they bound how far the
    /// nearest surface point can be, in x, from a point at a given depth.
    largest_slope: f64,
    /// The highest point of the envelope (m): nothing above it can touch.
    max_height_m: f64,
}

/// What lies on top of the envelope over an interval.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Element {
    Ground(usize),
    Cap(usize),
}

/// Heights closer than this are one (m): collinear polyline segments merge into one piece.
const SAME_M: f64 = 1e-12;

/// How the candidate boundaries between caps are found and the cap on top between two of them.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Method {
    /// The upper envelope of the caps by divide and conquer: O(n log n) in the caps.
    Envelope,
    /// Every crossing of two overlapping caps, each interval decided by a scan over the caps:
    /// quadratic or worse, the reference the envelope is tested against.
    Exhaustive,
}

/// A cap as its circle: (x of the centre, z of the centre, radius).
type Cap = (f64, f64, f64);

/// The height of a cap at x; −∞ outside its open interval (cx − r, cx + r).
#[inline]
fn cap_height(cap: Cap, x: f64) -> f64 {
    let (cx, cz, r) = cap;
    if cx - r < x && (x - cx).abs() < r {
        cz + (r * r - (x - cx) * (x - cx)).sqrt()
    } else {
        f64::NEG_INFINITY
    }
}

/// Part of the upper envelope of some caps: over [x_from, x_to), the cap on top (None: no cap).
type EnvelopePiece = (f64, f64, Option<usize>);

/// The upper envelope of the caps `order` (sorted by left end; `rank[j]` is cap j's place in
/// it): the envelopes of both halves, merged. Two circles cross at most twice, so an envelope has
/// O(n) pieces and the whole is O(n log n). A tie goes to the cap earlier in `order`.
fn cap_envelope(caps: &[Cap], order: &[usize], rank: &[usize]) -> Vec<EnvelopePiece> {
    match order {
        [] => vec![(f64::NEG_INFINITY, f64::INFINITY, None)],
        [j] => {
            let (cx, _, r) = caps[*j];
            vec![(f64::NEG_INFINITY, cx - r, None), (cx - r, cx + r, Some(*j)), (cx + r, f64::INFINITY, None)]
        }
        _ => {
            let (left, right) = order.split_at(order.len() / 2);
            merge_envelopes(&cap_envelope(caps, left, rank), &cap_envelope(caps, right, rank), caps, rank)
        }
    }
}

fn merge_envelopes(a: &[EnvelopePiece], b: &[EnvelopePiece], caps: &[Cap], rank: &[usize]) -> Vec<EnvelopePiece> {
    let mut out: Vec<EnvelopePiece> = Vec::with_capacity(a.len() + b.len());
    let mut push = |lo: f64, hi: f64, top: Option<usize>| {
        if lo >= hi {
            return;
        }
        match out.last_mut() {
            Some(last) if last.2 == top => last.1 = hi,
            _ => out.push((lo, hi, top)),
        }
    };
    let (mut i, mut k, mut lo) = (0, 0, f64::NEG_INFINITY);
    while i < a.len() && k < b.len() {
        let hi = a[i].1.min(b[k].1);
        match (a[i].2, b[k].2) {
            (Some(p), Some(q)) => {
                // The crossing as the exhaustive method computes it: the earlier cap first.
                let (p, q) = if rank[p] < rank[q] { (p, q) } else { (q, p) };
                let mut from = lo;
                let crossings = circle_circle(caps[p], caps[q]);
                let mut inside: Vec<f64> = crossings.into_iter().filter(|&x| x > lo && x < hi).collect();
                inside.sort_by(f64::total_cmp);
                for to in inside.into_iter().chain([hi]) {
                    let mid = 0.5 * (from + to);
                    let top = if cap_height(caps[q], mid) > cap_height(caps[p], mid) { q } else { p };
                    push(from, to, Some(top));
                    from = to;
                }
            }
            (p, None) => push(lo, hi, p),
            (None, q) => push(lo, hi, q),
        }
        if a[i].1 == hi {
            i += 1;
        }
        if b[k].1 == hi {
            k += 1;
        }
        lo = hi;
    }
    out
}

impl Terrain {
    /// The terrain of a spec, in O(n log n) of its points and rocks (and the ground segments under
    /// each rock).
    pub fn new(spec: &TerrainSpec) -> Result<Terrain, String> {
        Self::build(spec, Method::Envelope)
    }

    /// The same terrain found the straightforward way: every crossing of two overlapping rocks a
    /// candidate boundary, each interval decided by a scan over every rock (quadratic in the
    /// rocks, cubic in a dense field). For tests of `new`, which must give the same pieces.
    #[doc(hidden)]
    pub fn new_exhaustive(spec: &TerrainSpec) -> Result<Terrain, String> {
        Self::build(spec, Method::Exhaustive)
    }

    fn build(spec: &TerrainSpec, method: Method) -> Result<Terrain, String> {
        validate(spec)?;
        let ground = ground_lines(&spec.points_m);
        let ground_starts: Vec<f64> = ground.iter().skip(1).map(|g| g.0).collect();
        let ground_at = |x: f64| ground[ground_starts.partition_point(|&s| s <= x)].2;
        let caps: Vec<Cap> = spec
            .rocks
            .iter()
            .map(|r| (r.x_m, ground_at(r.x_m).height_m(r.x_m) + r.height_m - r.radius_m, r.radius_m))
            .collect();

        // Candidate boundaries: polyline vertices, cap ends, cap–ground and cap–cap crossings,
        // patch edges. Between two neighbouring candidates one element is on top.
        let mut cuts: Vec<f64> = ground_starts.clone();
        for &(cx, cz, r) in &caps {
            cuts.extend([cx - r, cx + r]);
            let first = ground_starts.partition_point(|&s| s <= cx - r);
            let last = ground_starts.partition_point(|&s| s <= cx + r);
            for (lo, hi, line) in &ground[first..=last] {
                for x in circle_line(cx, cz, r, line) {
                    if x >= *lo && x <= *hi {
                        cuts.push(x);
                    }
                }
            }
        }
        let mut by_left: Vec<usize> = (0..caps.len()).collect();
        by_left.sort_by(|&a, &b| (caps[a].0 - caps[a].2).total_cmp(&(caps[b].0 - caps[b].2)));
        let envelope = match method {
            Method::Envelope => {
                let mut rank = vec![0; caps.len()];
                for (place, &j) in by_left.iter().enumerate() {
                    rank[j] = place;
                }
                // Only the crossings on the caps' own envelope can be boundaries of the whole.
                let envelope = cap_envelope(&caps, &by_left, &rank);
                cuts.extend(envelope.iter().skip(1).map(|piece| piece.0));
                envelope
            }
            Method::Exhaustive => {
                for (i, &a) in by_left.iter().enumerate() {
                    for &b in &by_left[i + 1..] {
                        if caps[b].0 - caps[b].2 >= caps[a].0 + caps[a].2 {
                            break;
                        }
                        cuts.extend(circle_circle(caps[a], caps[b]));
                    }
                }
                vec![]
            }
        };
        let envelope_starts: Vec<f64> = envelope.iter().skip(1).map(|piece| piece.0).collect();
        for p in &spec.friction_patches {
            cuts.extend([p.x_from_m, p.x_to_m]);
        }
        cuts.retain(|x| x.is_finite());
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();

        let mut patches = spec.friction_patches.clone();
        patches.sort_by(|a, b| a.x_from_m.total_cmp(&b.x_from_m));
        let mu_at = |x: f64| {
            let k = patches.partition_point(|p| p.x_from_m <= x);
            match k.checked_sub(1).map(|k| patches[k]) {
                Some(p) if x < p.x_to_m => p.mu0,
                _ => f64::NAN,
            }
        };
        let element_at = |x: f64| {
            let k = ground_starts.partition_point(|&s| s <= x);
            let (mut best, mut z) = (Element::Ground(k), ground[k].2.height_m(x));
            let mut consider = |j: usize| {
                let zj = cap_height(caps[j], x);
                if zj > z {
                    (best, z) = (Element::Cap(j), zj);
                }
            };
            match method {
                Method::Envelope => {
                    if let Some(j) = envelope[envelope_starts.partition_point(|&s| s <= x)].2 {
                        consider(j);
                    }
                }
                Method::Exhaustive => {
                    let n = by_left.partition_point(|&j| caps[j].0 - caps[j].2 < x);
                    for &j in &by_left[..n] {
                        consider(j);
                    }
                }
            }
            best
        };
        let shape_of = |e: Element| match e {
            Element::Ground(k) => ground[k].2,
            Element::Cap(j) => Shape::Arc { cx_m: caps[j].0, cz_m: caps[j].1, radius_m: caps[j].2 },
        };

        let mut edges = Vec::with_capacity(cuts.len() + 2);
        edges.push(f64::NEG_INFINITY);
        edges.extend(&cuts);
        edges.push(f64::INFINITY);
        let mut pieces: Vec<Piece> = Vec::new();
        for w in edges.windows(2) {
            let (lo, hi) = (w[0], w[1]);
            let mid = match (lo.is_finite(), hi.is_finite()) {
                (false, true) => hi - 1.0,
                (true, false) => lo + 1.0,
                (false, false) => 0.0,
                (true, true) => 0.5 * (lo + hi),
            };
            let (shape, mu0) = (shape_of(element_at(mid)), mu_at(mid));
            if let Some(last) = pieces.last_mut() {
                if same_mu(last.mu0, mu0) && same_curve(&last.shape, &shape, lo) {
                    last.x_to_m = hi;
                    continue;
                }
            }
            pieces.push(Piece { x_from_m: lo, x_to_m: hi, shape, mu0 });
        }
        let starts: Vec<f64> = pieces.iter().skip(1).map(|p| p.x_from_m).collect();
        let (grid, grid_x0_m, grid_per_m) = grid_over(&starts);
        // Convex corners, and the tops of caps: the points a body edge can rest on.
        let mut peaks = Vec::new();
        for (k, piece) in pieces.iter().enumerate() {
            if let Shape::Arc { cx_m, cz_m, radius_m } = piece.shape {
                if cx_m > piece.x_from_m && cx_m < piece.x_to_m {
                    peaks.push([cx_m, cz_m + radius_m]);
                }
            }
            if let Some(next) = pieces.get(k + 1) {
                let x = next.x_from_m;
                // Convex: the slope drops across the corner.
                if next.slope(x) < piece.slope(x) - 1e-12 {
                    peaks.push([x, next.height_m(x)]);
                }
            }
        }
        let largest_slope = pieces
            .iter()
            .map(|p| match p.shape {
                Shape::Line { slope, .. } => slope.abs(),
                Shape::Arc { .. } => f64::INFINITY,
            })
            .fold(0.0, f64::max);
        // The polyline's highest vertex (0 without points), or a cap's top.
        let ground_top = spec.points_m.iter().map(|p| p[1]).reduce(f64::max).unwrap_or(0.0);
        let max_height_m = caps.iter().map(|&(_, cz, r)| cz + r).fold(ground_top, f64::max);
        Ok(Terrain {
            friction_patches: spec.friction_patches.clone(),
            pieces,
            starts,
            grid,
            grid_x0_m,
            grid_per_m,
            peaks,
            largest_slope,
            max_height_m,
        })
    }

    pub fn friction_patches(&self) -> &[FrictionPatch] {
        &self.friction_patches
    }

    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// x of the boundaries between pieces.
    pub fn boundaries(&self) -> &[f64] {
        &self.starts
    }

    /// Convex corners [x, z] of the envelope and the tops of rock caps, by x.
    pub fn peaks(&self) -> &[[f64; 2]] {
        &self.peaks
    }

    /// The highest point of the surface (m).
    pub fn max_height_m(&self) -> f64 {
        self.max_height_m
    }

    /// The peaks with x in [lo, hi].
    pub fn peaks_between(&self, x_lo_m: f64, x_hi_m: f64) -> &[[f64; 2]] {
        let a = self.peaks.partition_point(|p| p[0] < x_lo_m);
        let b = self.peaks.partition_point(|p| p[0] <= x_hi_m);
        &self.peaks[a..b.max(a)]
    }

    /// The piece whose [x_from, x_to) holds x.
    #[inline]
    pub fn piece_index(&self, x_m: f64) -> usize {
        let u = (x_m - self.grid_x0_m) * self.grid_per_m;
        if !(u >= 0.0 && u < self.grid.len() as f64) {
            return self.starts.partition_point(|&s| s <= x_m);
        }
        let mut k = self.grid[u as usize] as usize;
        while k < self.starts.len() && self.starts[k] <= x_m {
            k += 1;
        }
        k
    }

    /// `piece_index`, starting from a guess (the piece of the last lookup): a tip or a vertex
    /// moves little between evaluations, so this is usually one or two comparisons.
    #[inline]
    pub fn piece_index_near(&self, x_m: f64, guess: usize) -> usize {
        let n = self.pieces.len();
        let k = guess.min(n - 1);
        let p = &self.pieces[k];
        if x_m >= p.x_from_m {
            if x_m < p.x_to_m {
                return k;
            }
            if k + 1 < n && x_m < self.pieces[k + 1].x_to_m {
                return k + 1;
            }
        } else if k > 0 && x_m >= self.pieces[k - 1].x_from_m {
            return k - 1;
        }
        self.piece_index(x_m)
    }

    /// The piece under x; exactly at a boundary, the one on the side of `direction` (its sign).
    #[inline]
    pub fn piece_index_toward(&self, x_m: f64, direction: f64) -> usize {
        let k = self.piece_index(x_m);
        if direction < 0.0 && k > 0 && self.starts[k - 1] == x_m {
            k - 1
        } else {
            k
        }
    }

    #[inline]
    pub fn height_m(&self, x_m: f64) -> f64 {
        self.pieces[self.piece_index(x_m)].height_m(x_m)
    }

    #[inline]
    pub fn slope(&self, x_m: f64) -> f64 {
        self.pieces[self.piece_index(x_m)].slope(x_m)
    }

    #[inline]
    pub fn normal(&self, x_m: f64) -> [f64; 2] {
        self.pieces[self.piece_index(x_m)].normal(x_m)
    }

    /// μ0 of the patch at x; NaN outside patches.
    #[inline]
    pub fn mu0(&self, x_m: f64) -> f64 {
        self.pieces[self.piece_index(x_m)].mu0
    }

    /// A point below the envelope: its distance to the nearest point of the surface (exact,
    /// continuous in p), that point and the direction out. None on or above the surface.
    pub fn penetration(&self, p_m: [f64; 2]) -> Option<Penetration> {
        if p_m[1] >= self.max_height_m {
            return None;
        }
        let below = self.height_m(p_m[0]) - p_m[1];
        if !(below > 0.0) {
            return None;
        }
        // The nearest point lies within the vertical depth of p, in x; on lines no steeper than
        // s, within depth·s/√(1+s²) ≤ depth.
        let reach = if self.largest_slope.is_finite() {
            below * self.largest_slope / (1.0 + self.largest_slope * self.largest_slope).sqrt()
        } else {
            below
        };
        let first = self.piece_index(p_m[0] - reach);
        let last = self.piece_index(p_m[0] + reach);
        let mut best = ([p_m[0], p_m[1] + below], below);
        for piece in &self.pieces[first..=last] {
            let (q, d) = piece.nearest(p_m);
            if d < best.1 {
                best = (q, d);
            }
        }
        let (q, depth_m) = best;
        let push = if depth_m > 0.0 { [(q[0] - p_m[0]) / depth_m, (q[1] - p_m[1]) / depth_m] } else { [0.0, 1.0] };
        Some(Penetration { depth_m, surface_point_m: q, push })
    }
}

fn validate(spec: &TerrainSpec) -> Result<(), String> {
    for (k, p) in spec.points_m.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(format!("terrain.points_m[{k}] = [{}, {}]: give finite numbers (m)", p[0], p[1]));
        }
        if k > 0 && !(p[0] > spec.points_m[k - 1][0]) {
            let before = spec.points_m[k - 1][0];
            let what = if p[0] == before { "a duplicate x" } else { "an overhang (x goes back)" };
            return Err(format!(
                "terrain.points_m[{k}]: x = {} m after x = {before} m is {what}; x must increase strictly",
                p[0]
            ));
        }
    }
    for (k, r) in spec.rocks.iter().enumerate() {
        if !(r.x_m.is_finite()
            && r.radius_m.is_finite()
            && r.radius_m > 0.0
            && r.height_m > 0.0
            && r.height_m < r.radius_m)
        {
            return Err(format!(
                "terrain.rocks[{k}] = {{x_m = {}, radius_m = {}, height_m = {}}}: need radius_m > 0 and \
                 0 < height_m < radius_m (a cap whose feet meet the ground below 90°)",
                r.x_m, r.radius_m, r.height_m
            ));
        }
    }
    let mut patches: Vec<(usize, &FrictionPatch)> = spec.friction_patches.iter().enumerate().collect();
    for (k, p) in &patches {
        if !(p.x_from_m.is_finite()
            && p.x_to_m.is_finite()
            && p.x_to_m > p.x_from_m
            && p.mu0 >= 0.0
            && p.mu0.is_finite())
        {
            return Err(format!(
                "terrain.friction_patches[{k}] = {{x_from_m = {}, x_to_m = {}, mu0 = {}}}: need finite \
                 x_from_m < x_to_m and mu0 >= 0",
                p.x_from_m, p.x_to_m, p.mu0
            ));
        }
    }
    patches.sort_by(|a, b| a.1.x_from_m.total_cmp(&b.1.x_from_m));
    for w in patches.windows(2) {
        if w[1].1.x_from_m < w[0].1.x_to_m {
            return Err(format!(
                "terrain.friction_patches[{}] and [{}] overlap ({} m < {} m): give disjoint patches",
                w[0].0, w[1].0, w[1].1.x_from_m, w[0].1.x_to_m
            ));
        }
    }
    Ok(())
}

/// The lookup grid of a sorted list of boundaries: one bucket per boundary on average.
fn grid_over(starts: &[f64]) -> (Vec<u32>, f64, f64) {
    let (Some(&first), Some(&last)) = (starts.first(), starts.last()) else { return (vec![], 0.0, 0.0) };
    if !(last > first) || starts.len() > u32::MAX as usize {
        return (vec![], 0.0, 0.0);
    }
    let buckets = starts.len().clamp(1, 1 << 24);
    let per_m = buckets as f64 / (last - first);
    let mut grid = Vec::with_capacity(buckets);
    let mut k = 0;
    for b in 0..buckets {
        let x = first + b as f64 / per_m;
        while k < starts.len() && starts[k] < x {
            k += 1;
        }
        // Pieces that start strictly before the node; the scan finishes the count.
        grid.push(k as u32);
    }
    (grid, first, per_m)
}

/// The ground polyline as lines (x_from, x_to, line), level beyond its end points.
fn ground_lines(points: &[[f64; 2]]) -> Vec<(f64, f64, Shape)> {
    let level = |x: f64, z: f64| Shape::Line { x0_m: x, z0_m: z, slope: 0.0 };
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return vec![(f64::NEG_INFINITY, f64::INFINITY, level(0.0, 0.0))];
    };
    let mut lines = vec![(f64::NEG_INFINITY, first[0], level(first[0], first[1]))];
    for w in points.windows(2) {
        let slope = (w[1][1] - w[0][1]) / (w[1][0] - w[0][0]);
        lines.push((w[0][0], w[1][0], Shape::Line { x0_m: w[0][0], z0_m: w[0][1], slope }));
    }
    lines.push((last[0], f64::INFINITY, level(last[0], last[1])));
    lines
}

/// x where the circle meets the line.
fn circle_line(cx: f64, cz: f64, r: f64, line: &Shape) -> Vec<f64> {
    let Shape::Line { x0_m, z0_m, slope } = *line else { return vec![] };
    // (x − cx)² + (z0 + s(x − x0) − cz)² = r², in u = x − cx.
    let c0 = z0_m + slope * (cx - x0_m) - cz;
    let (a, b, c) = (1.0 + slope * slope, 2.0 * slope * c0, c0 * c0 - r * r);
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return vec![];
    }
    let root = disc.sqrt();
    vec![cx + (-b - root) / (2.0 * a), cx + (-b + root) / (2.0 * a)]
}

/// x where two circles meet.
fn circle_circle(a: Cap, b: Cap) -> Vec<f64> {
    let (dx, dz) = (b.0 - a.0, b.1 - a.1);
    let d = dx.hypot(dz);
    if d == 0.0 || d > a.2 + b.2 || d < (a.2 - b.2).abs() {
        return vec![];
    }
    let along = (a.2 * a.2 - b.2 * b.2 + d * d) / (2.0 * d);
    let across = (a.2 * a.2 - along * along).max(0.0).sqrt();
    let (mx, _) = (a.0 + along * dx / d, a.1 + along * dz / d);
    vec![mx - across * dz / d, mx + across * dz / d]
}

fn same_mu(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

/// Two shapes that are one curve (the same arc, or collinear lines meeting at x).
fn same_curve(a: &Shape, b: &Shape, x: f64) -> bool {
    match (a, b) {
        (Shape::Arc { .. }, Shape::Arc { .. }) => a == b,
        (Shape::Line { slope: sa, .. }, Shape::Line { slope: sb, .. }) => {
            let x = if x.is_finite() { x } else { 0.0 };
            (sa - sb).abs() <= 1e-14 * (1.0 + sa.abs()) && (a.height_m(x) - b.height_m(x)).abs() <= SAME_M
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn terrain(points: &[[f64; 2]], rocks: &[Rock]) -> Terrain {
        Terrain::new(&TerrainSpec { points_m: points.to_vec(), rocks: rocks.to_vec(), friction_patches: vec![] })
            .unwrap()
    }

    #[test]
    fn a_flat_profile_is_one_level_piece() {
        let t = terrain(&[[-1.0, 0.0], [0.0, 0.0], [2.0, 0.0]], &[]);
        assert_eq!(t.pieces().len(), 1);
        assert_eq!(t.height_m(5.0), 0.0);
        assert_eq!(t.normal(-3.0), [0.0, 1.0]);
        assert!(t.peaks().is_empty());
    }

    #[test]
    fn a_polyline_has_its_vertices_as_boundaries_and_convex_ones_as_peaks() {
        let t = terrain(&[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]], &[]);
        assert_eq!(t.boundaries(), &[0.0, 1.0, 2.0]);
        assert_eq!(t.peaks(), &[[1.0, 1.0]]);
        assert!((t.height_m(0.25) - 0.25).abs() < 1e-15);
        assert!((t.height_m(1.5) - 0.5).abs() < 1e-15);
        assert_eq!(t.height_m(-4.0), 0.0);
        assert_eq!(t.piece_index_toward(1.0, -1.0), 1);
        assert_eq!(t.piece_index_toward(1.0, 1.0), 2);
        let n = t.normal(0.5);
        let h = 0.5f64.sqrt();
        assert!((n[0] + h).abs() < 1e-15 && (n[1] - h).abs() < 1e-15);
    }

    #[test]
    fn a_rock_is_a_circular_cap_with_joints_at_its_feet() {
        let (r, h) = (0.01, 0.004);
        let t = terrain(&[], &[Rock { x_m: 0.1, radius_m: r, height_m: h }]);
        assert_eq!(t.pieces().len(), 3);
        let foot = (r * r - (r - h) * (r - h)).sqrt();
        let b = t.boundaries();
        assert!((b[0] - (0.1 - foot)).abs() < 1e-15 && (b[1] - (0.1 + foot)).abs() < 1e-15);
        assert!((t.height_m(0.1) - h).abs() < 1e-15);
        // The corners at the feet are concave: the top is the only peak.
        assert_eq!(t.peaks(), &[[0.1, h]]);
        // On the cap at angle a from the top: z = zc + r cos a, normal (sin a, cos a).
        let a = 0.3f64;
        let x = 0.1 + r * a.sin();
        assert!((t.height_m(x) - (h - r + r * a.cos())).abs() < 1e-15);
        let n = t.normal(x);
        assert!((n[0] - a.sin()).abs() < 1e-13 && (n[1] - a.cos()).abs() < 1e-13);
    }

    #[test]
    fn penetration_is_the_distance_to_the_nearest_surface_point() {
        let (r, h) = (0.01, 0.004);
        let t = terrain(&[], &[Rock { x_m: 0.0, radius_m: r, height_m: h }]);
        // Inside the cap, on the ray at angle a: depth r − distance from the centre.
        let a = 0.4f64;
        let d = 0.007;
        let zc = h - r;
        let p = [d * a.sin(), zc + d * a.cos()];
        let pen = t.penetration(p).unwrap();
        assert!((pen.depth_m - (r - d)).abs() < 1e-15);
        assert!((pen.push[0] - a.sin()).abs() < 1e-12 && (pen.push[1] - a.cos()).abs() < 1e-12);
        assert!((pen.surface_point_m[0] - r * a.sin()).abs() < 1e-15);
        // Under level ground next to the rock: straight up.
        let pen = t.penetration([0.05, -1e-4]).unwrap();
        assert!((pen.depth_m - 1e-4).abs() < 1e-18 && pen.push == [0.0, 1.0]);
        assert!(t.penetration([0.05, 1e-9]).is_none());
        // Near a foot, below the ground: the foot corner is nearer than the vertical.
        let foot = (r * r - (r - h) * (r - h)).sqrt();
        let pen = t.penetration([foot + 1e-4, -1e-4]).unwrap();
        assert!(pen.depth_m <= 1e-4);
    }

    #[test]
    fn overlapping_rocks_meet_in_a_valley_and_their_tops_are_peaks() {
        let rock = |x| Rock { x_m: x, radius_m: 0.01, height_m: 0.005 };
        let t = terrain(&[], &[rock(0.0), rock(0.012)]);
        assert_eq!(t.pieces().len(), 4);
        assert!((t.boundaries()[1] - 0.006).abs() < 1e-15);
        assert_eq!(t.peaks(), &[[0.0, 0.005], [0.012, 0.005]]);
        assert_eq!(t.peaks_between(0.001, 0.011).len(), 0);
        assert_eq!(t.peaks_between(0.0, 0.02).len(), 2);
    }

    #[test]
    fn a_rock_stands_out_from_the_ground_under_its_centre() {
        let t = terrain(&[[-1.0, 0.0], [0.0, 1.0], [1.0, 0.0]], &[Rock { x_m: 0.0, radius_m: 0.5, height_m: 0.1 }]);
        assert_eq!(t.pieces().len(), 5);
        assert!((t.height_m(0.0) - 1.1).abs() < 1e-15);
        // The hill's vertex is under the cap: the only peak is the cap's top.
        assert_eq!(t.peaks(), &[[0.0, 1.1]]);
        assert!((t.max_height_m() - 1.1).abs() < 1e-15);
        assert_eq!(terrain(&[[0.0, -1.0], [1.0, -2.0]], &[]).max_height_m(), -1.0);
    }

    #[test]
    fn friction_patches_split_pieces_and_give_mu0() {
        let spec = TerrainSpec {
            points_m: vec![],
            rocks: vec![],
            friction_patches: vec![FrictionPatch { x_from_m: 0.2, x_to_m: 0.3, mu0: 0.1 }],
        };
        let t = Terrain::new(&spec).unwrap();
        assert_eq!(t.pieces().len(), 3);
        assert_eq!(t.mu0(0.25), 0.1);
        assert!(t.mu0(0.3).is_nan() && t.mu0(0.1).is_nan());
    }

    #[test]
    fn the_grid_lookup_agrees_with_a_binary_search() {
        let points: Vec<[f64; 2]> =
            (0..2000).map(|k| [0.001 * k as f64 + 1e-4 * ((k * 7) % 5) as f64, 1e-3 * ((k * 13) % 7) as f64]).collect();
        let rocks =
            vec![Rock { x_m: 0.5, radius_m: 0.05, height_m: 0.02 }, Rock { x_m: 1.2, radius_m: 0.01, height_m: 0.004 }];
        let t = terrain(&points, &rocks);
        for j in 0..20_000 {
            let x = -0.1 + 2.2 * j as f64 / 20_000.0;
            assert_eq!(t.piece_index(x), t.starts.partition_point(|&s| s <= x), "x = {x}");
        }
        for &b in t.boundaries() {
            assert_eq!(t.piece_index(b), t.starts.partition_point(|&s| s <= b));
        }
        let mut guess = 0;
        for j in 0..20_000 {
            // Forward and back, in small and large strides.
            let x = -0.1 + 2.2 * ((j * 7919) % 20_000) as f64 / 20_000.0 * if j % 3 == 0 { 1.0 } else { 0.999 };
            let k = t.piece_index_near(x, guess);
            assert_eq!(k, t.piece_index(x), "x = {x}");
            guess = k;
        }
    }

    #[test]
    fn bad_specs_name_the_key_and_the_value() {
        let bad = |spec: TerrainSpec| Terrain::new(&spec).unwrap_err();
        let e = bad(TerrainSpec { points_m: vec![[0.0, 0.0], [0.0, 1.0]], ..Default::default() });
        assert!(e.contains("terrain.points_m[1]") && e.contains("duplicate"), "{e}");
        let e = bad(TerrainSpec { points_m: vec![[0.0, 0.0], [-1.0, 1.0]], ..Default::default() });
        assert!(e.contains("overhang"), "{e}");
        let e =
            bad(TerrainSpec { rocks: vec![Rock { x_m: 0.0, radius_m: 0.01, height_m: 0.02 }], ..Default::default() });
        assert!(e.contains("terrain.rocks[0]") && e.contains("0.02"), "{e}");
        let p = |a, b| FrictionPatch { x_from_m: a, x_to_m: b, mu0: 0.2 };
        let e = bad(TerrainSpec { friction_patches: vec![p(0.0, 1.0), p(0.5, 2.0)], ..Default::default() });
        assert!(e.contains("overlap"), "{e}");
    }
}
