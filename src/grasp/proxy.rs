//! Soft-finger proxies: the compliant fingertips h̃ of eq 8–9.
//!
//! Each animated fingertip is a sphere god-object (Zilles & Salisbury 1995) with the
//! soft-finger friction model of Barbagli et al. 2004: it tracks its reference fingertip h_i
//! (eq 7) but never enters a mesh, sticks while the reference stays inside the static friction
//! cone projected from the contact, slides to the dynamic cone's boundary otherwise, and limits
//! its twist about the contact normal by torsional friction proportional to the cone.
//!
//! Why a sphere with exact queries rather than a point with a penetration tolerance: the
//! fingertip pad has a size, grasps of small features (the hourglass waist, a pawn's neck)
//! depend on it, and the force of eq 10 must not jump when a point proxy would catch on an
//! edge. The swept query makes the no-penetration promise hold for arbitrarily fast motion;
//! the closest-point query keeps the proxy on the surface when sliding over convex regions.
//!
//! A proxy in contact is stored in the touched object's frame, so when physics moves the
//! object the fingertip moves with it (a grasped block carries the fingers along) and friction
//! is evaluated relative to the object's surface. Free proxies are stored in the world frame.
//! Objects that move into a free proxy push it (relative sweep in the object's frame).
//!
//! # Temporal coherence (why the cache is exact)
//!
//! The god-object constraint of eq 9 (P(h_i): the proxy follows the reference but never
//! enters a mesh) is only as good as the queries it rests on, so the cache that makes them
//! fast must not change a single answer. Each proxy keeps, per object, a
//! [`Neighbourhood`]: the BVH subtrees holding every triangle within a radius R of a centre
//! c, in the object's own frame (so the object moving does not stale it). A query this tick
//! at local point p that can only find triangles within d of p (the closest point bounded by
//! d; a sweep by d = |displacement| + radius) uses it only when |p − c| + d ≤ R: then every
//! triangle within d of p is within R of c, hence in the cached subtrees (see
//! [`MeshBvh::neighbourhood`]), and a traversal from them returns what one from the root
//! returns. Otherwise, on a teleport, a fast sweep or a different mesh behind the same
//! object index, the cache is rebuilt around p with R = d + [`CACHE_MARGIN`], or, when that
//! is not small (d > [`MAX_CACHED_REACH`], or too many subtrees), the query descends from
//! the root. Between ticks the pad moves by at most its displacement, so one neighbourhood
//! serves many ticks. The cache is plain inline data: an update still never allocates.
//!
//! Each proxy also remembers the last [`RECENT_TRIANGLES`] triangles it touched per object
//! and hands them to every sweep as seeds: pressed into a groove (the pawn under its
//! collar) the next first contact is nearly always one of them, and a hit found before the
//! descent prunes it. Seeds only tighten a bound the full traversal reaches anyway (ties
//! go to the lowest index), so they change no answer either; off with the cache.

use crate::geom::MeshBvh;
use crate::geom::bvh::Neighbourhood;
use crate::math::{Pose, twist_swing};
use glam::{DQuat, DVec3};
use std::sync::Arc;

pub use crate::types::ProxyContact;

/// Soft-finger parameters. Defaults follow the paper's setup and Barbagli et al.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProxyParams {
    /// Fingertip sphere radius, metres.
    pub radius: f64,
    /// Static friction coefficient μs: the proxy sticks while |tangential| ≤ μs·depth.
    pub mu_static: f64,
    /// Dynamic friction coefficient μd: a sliding proxy stops at |tangential| = μd·depth.
    pub mu_dynamic: f64,
    /// Torsional coefficient μt (dimensionless): the allowed twist about the normal is
    /// μt·(μ·depth)/radius, i.e. the friction cone's radius seen as an arc on the pad.
    pub torsion: f64,
    /// Gap kept after a swept contact, so the next sweep starts outside (numerical skin).
    pub skin: f64,
    /// Extra distance beyond `radius` at which the proxy still counts as touching.
    pub contact_margin: f64,
    /// Collide-and-slide iterations per update (3 constraint planes make a corner).
    pub max_iterations: usize,
}

impl Default for ProxyParams {
    fn default() -> Self {
        Self {
            radius: 0.005,
            mu_static: 0.5,
            mu_dynamic: 0.4,
            torsion: 0.5,
            skin: 1e-8,
            contact_margin: 2e-5,
            max_iterations: 4,
        }
    }
}

/// Friction of one surface against the fingertip pad (overrides [`ProxyParams`]' values).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurfaceFriction {
    pub mu_static: f64,
    pub mu_dynamic: f64,
    pub torsion: f64,
}

/// A rigid object the proxies can touch: its mesh BVH and its pose this tick and last tick.
#[derive(Clone, Debug)]
pub struct ProxyObject {
    pub bvh: Arc<MeshBvh>,
    pub pose: Pose,
    pub prev_pose: Pose,
    /// The object's own pad friction; `None` uses the proxy's defaults.
    pub friction: Option<SurfaceFriction>,
}

impl ProxyObject {
    pub fn new(bvh: Arc<MeshBvh>, pose: Pose) -> Self {
        Self {
            bvh,
            pose,
            prev_pose: pose,
            friction: None,
        }
    }

    /// Sets this tick's pose, remembering the last one for relative motion.
    pub fn set_pose(&mut self, pose: Pose) {
        self.prev_pose = self.pose;
        self.pose = pose;
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Anchor {
    World,
    Object(usize),
}

/// Objects (by index) a proxy keeps a [`Neighbourhood`] for; others are queried from the root.
pub const CACHED_OBJECTS: usize = 4;
/// Slack of a rebuilt neighbourhood beyond the query's reach: how far the pad may wander
/// (~15 ticks at 0.1 m/s and 1 kHz) before the cache is rebuilt.
pub const CACHE_MARGIN: f64 = 2e-3;
/// Queries reaching farther than this (fast sweeps, teleports) skip the cache.
pub const MAX_CACHED_REACH: f64 = 0.02;
/// Triangles per object a proxy remembers touching (swept hits and contacts), tested first
/// by the next sweep on that object (see [`MeshBvh::sweep_sphere_near`]).
pub const RECENT_TRIANGLES: usize = 4;

/// How a proxy's queries used its temporal-coherence cache (cumulative; for tests and the
/// benchmark).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CoherenceStats {
    /// Queries answered from a neighbourhood built on an earlier query.
    pub hits: u64,
    /// Neighbourhoods (re)built because the cached one did not cover the query.
    pub rebuilds: u64,
    /// Queries that descended from the root (cache off, reach too long, or no
    /// neighbourhood fitted).
    pub from_root: u64,
}

/// One fingertip's soft-finger proxy. Allocation-free to update.
#[derive(Clone, Debug)]
pub struct FingerProxy {
    params: ProxyParams,
    anchor: Anchor,
    /// Position and orientation in the anchor's frame.
    local_pos: DVec3,
    local_rot: DQuat,
    /// World position at the end of the last update (for objects moving into a free proxy).
    last_world: DVec3,
    /// Contact normal in the anchor object's frame.
    local_normal: DVec3,
    hint: Option<u32>,
    sliding: bool,
    twisting: bool,
    contact: Option<ProxyContact>,
    /// Distance from the centre to the nearest mesh at the end of the last update (or a
    /// lower bound on it), in the anchor's frame.
    clearance: f64,
    initialised: bool,
    /// Temporal-coherence cache per object index (module docs).
    hoods: [Option<Neighbourhood>; CACHED_OBJECTS],
    /// Per cached object, the last triangles touched (most recent first, `u32::MAX` empty):
    /// in a groove the next sweep's first contact is nearly always one of them, and a hit
    /// found first lets the sweep prune the hundreds of triangles the pad is a hair from.
    recent: [[u32; RECENT_TRIANGLES]; CACHED_OBJECTS],
    coherence: bool,
    stats: CoherenceStats,
}

struct Hit {
    t: f64,
    object: usize,
    triangle: u32,
}

impl FingerProxy {
    pub fn new(params: ProxyParams) -> Self {
        Self {
            params,
            anchor: Anchor::World,
            local_pos: DVec3::ZERO,
            local_rot: DQuat::IDENTITY,
            last_world: DVec3::ZERO,
            local_normal: DVec3::Y,
            hint: None,
            sliding: false,
            twisting: false,
            contact: None,
            clearance: 0.0,
            initialised: false,
            hoods: [None; CACHED_OBJECTS],
            recent: [[u32::MAX; RECENT_TRIANGLES]; CACHED_OBJECTS],
            coherence: true,
            stats: CoherenceStats::default(),
        }
    }

    /// Turns the temporal-coherence cache on (the default) or off. Answers are the same
    /// either way (module docs); off, every query descends from the BVH root.
    pub fn set_coherence(&mut self, on: bool) {
        self.coherence = on;
        self.hoods = [None; CACHED_OBJECTS];
        self.recent = [[u32::MAX; RECENT_TRIANGLES]; CACHED_OBJECTS];
    }

    /// Remembers that the pad touched `triangle` of object `k` (most recent first).
    fn touched(&mut self, k: usize, triangle: u32) {
        let Some(ring) = self.recent.get_mut(k) else {
            return;
        };
        let at = ring
            .iter()
            .position(|&t| t == triangle)
            .unwrap_or(RECENT_TRIANGLES - 1);
        ring.copy_within(0..at, 1);
        ring[0] = triangle;
    }

    /// The triangles to test first in a sweep on object `k` (none with the cache off, so
    /// the uncached proxy is the reference the cached one is checked against).
    fn seeds(&self, k: usize) -> [u32; RECENT_TRIANGLES] {
        match self.recent.get(k) {
            Some(ring) if self.coherence => *ring,
            _ => [u32::MAX; RECENT_TRIANGLES],
        }
    }

    pub fn coherence_stats(&self) -> CoherenceStats {
        self.stats
    }

    /// The neighbourhood to start a query on object `k` at local `p` reaching `reach` from:
    /// the cached one if it covers the query, else one rebuilt around `p`, else none.
    fn hood(&mut self, k: usize, bvh: &MeshBvh, p: DVec3, reach: f64) -> Option<&Neighbourhood> {
        if !self.coherence || k >= CACHED_OBJECTS || reach.is_nan() || reach > MAX_CACHED_REACH {
            self.stats.from_root += 1;
            return None;
        }
        if self.hoods[k].is_some_and(|h| h.covers(bvh, p, reach)) {
            self.stats.hits += 1;
        } else {
            self.hoods[k] = bvh.neighbourhood(p, reach + CACHE_MARGIN);
            match self.hoods[k] {
                Some(_) => self.stats.rebuilds += 1,
                None => self.stats.from_root += 1,
            }
        }
        self.hoods[k].as_ref()
    }

    pub fn params(&self) -> &ProxyParams {
        &self.params
    }

    pub fn set_params(&mut self, params: ProxyParams) {
        self.params = params;
    }

    pub fn contact(&self) -> Option<&ProxyContact> {
        self.contact.as_ref()
    }

    /// Forgets all state; the next update places the proxy at its reference (pushed out of
    /// any mesh it would start in).
    pub fn reset(&mut self) {
        let (coherence, stats) = (self.coherence, self.stats);
        *self = Self::new(self.params);
        self.coherence = coherence;
        self.stats = stats;
    }

    /// The compliant fingertip pose h̃_i in the world frame (eq 8).
    pub fn pose(&self, objects: &[ProxyObject]) -> Pose {
        match self.anchor {
            Anchor::World => Pose::new(self.local_rot, self.local_pos),
            Anchor::Object(k) => objects[k]
                .pose
                .mul_pose(&Pose::new(self.local_rot, self.local_pos)),
        }
    }

    /// Advances the proxy toward the reference fingertip pose `reference` (world frame, eq 7)
    /// and returns the compliant pose h̃_i (eq 9). Objects must keep their indices between
    /// calls. A non-finite reference leaves the proxy where it is.
    pub fn update(&mut self, reference: &Pose, objects: &[ProxyObject]) -> Pose {
        if !reference.is_finite() {
            return self.pose(objects);
        }
        if let Anchor::Object(k) = self.anchor
            && k >= objects.len()
        {
            self.reset();
        }
        let r = self.params.radius;
        let h = reference.translation;

        let mut p = if self.initialised {
            self.start_position(objects)
        } else {
            self.initialised = true;
            self.local_rot = reference.rotation;
            self.push_out(h, objects)
        };

        // Friction decision against the contact we held at the end of the last tick.
        let mut target = h;
        let mut slid = false;
        if let (Anchor::Object(k), Some(_)) = (self.anchor, self.contact) {
            let n = objects[k].pose.transform_vector(self.local_normal);
            let (t, s) = self.friction_target(p, h, n, self.sliding, self.friction_of(&objects[k]));
            target = t;
            slid = s;
        }

        // Small motions (well within the clearance measured at the end of the last tick) move
        // and resolve any overlap by projection; everything else sweeps.
        let disp = target - p;
        let bound = r + disp.length().max(1e-4);
        // The clearance measured last tick shrinks by at most how far the pad was carried
        // since (distance is 1-Lipschitz).
        let clearance = if self.clearance_valid(objects) {
            self.clearance - (p - self.last_world).length()
        } else {
            0.0
        };
        let mut nearest = None;
        let projected = if disp.length() < 0.5 * clearance {
            self.project_move(p, disp, bound, objects)
        } else {
            None
        };
        match projected {
            Some((q, near)) => {
                p = q;
                nearest = near;
            }
            None => {
                p = self.collide_and_slide(p, disp, h, &mut slid, objects);
                nearest = nearest.or(self.nearest_contact(p, objects, bound));
            }
        }

        // Stay on the surface while the reference is still pressing into it: sliding along a
        // tangent plane over a convex region would otherwise lift the pad off. Moving straight
        // toward the closest point c by the gap keeps every other point at least as far as c
        // was, so nothing is penetrated, c stays the closest point, and the query's answer
        // stays valid for `finish`.
        if let Some(c) = nearest.as_mut() {
            let gap = c.distance - r - self.params.skin;
            if gap > 0.0 && (p - h).dot(c.normal) > 0.0 {
                p -= c.normal * gap;
                c.distance -= gap;
            }
        }
        self.clearance = nearest.as_ref().map_or(bound, |c| c.distance);

        self.finish(p, h, reference.rotation, slid, nearest, objects)
    }

    /// The clearance kept from the last tick still bounds the distance to every mesh if no
    /// object moved relative to the proxy's frame (the touched object carries the proxy).
    fn clearance_valid(&self, objects: &[ProxyObject]) -> bool {
        objects.iter().enumerate().all(|(k, o)| {
            o.pose == o.prev_pose || matches!(self.anchor, Anchor::Object(a) if a == k)
        })
    }

    /// Moves by `disp` and pushes the sphere out of any overlap along the closest-point
    /// direction. Valid because |disp| is under half the start clearance: the distance
    /// function is 1-Lipschitz, so the centre stays outside every mesh and the direction from
    /// the closest point is outward. Returns `None` (use the sweep) if a push would be long
    /// enough to void that argument or the pushes do not settle.
    fn project_move(
        &mut self,
        p: DVec3,
        disp: DVec3,
        bound: f64,
        objects: &[ProxyObject],
    ) -> Option<(DVec3, Option<NearestContact>)> {
        let r = self.params.radius;
        let clear = r + self.params.skin;
        let mut q = p + disp;
        for _ in 0..self.params.max_iterations {
            match self.nearest_contact(q, objects, bound) {
                None => return Some((q, None)),
                Some(c) if c.distance >= r => return Some((q, Some(c))),
                Some(c) => {
                    let push = clear - c.distance;
                    if push >= 0.5 * c.distance {
                        return None;
                    }
                    q += c.normal * push;
                }
            }
        }
        None
    }

    /// Swept collide-and-slide toward `p + disp`; a fresh impact applies the cone again.
    fn collide_and_slide(
        &mut self,
        mut p: DVec3,
        mut disp: DVec3,
        h: DVec3,
        slid: &mut bool,
        objects: &[ProxyObject],
    ) -> DVec3 {
        let mut planes = [DVec3::ZERO; 3];
        let mut nplanes = 0usize;
        for _ in 0..self.params.max_iterations {
            if disp.length_squared() < 1e-30 {
                break;
            }
            let Some(hit) = self.sweep_all(p, disp, objects) else {
                p += disp;
                break;
            };
            p += disp * hit.t;
            let n = self.hit_normal(p, &hit, objects);
            p += n * self.params.skin;
            // A first impact from free flight applies the cone against this new surface; later
            // hits (creases, corners) only constrain what is left of the motion.
            let fresh = self.contact.is_none() && nplanes == 0;
            let rest = if fresh {
                let fr = self.friction_of(&objects[hit.object]);
                let (t, s) = self.friction_target(p, h, n, false, fr);
                *slid |= s;
                t - p
            } else {
                disp * (1.0 - hit.t)
            };
            if nplanes < 3 {
                planes[nplanes] = n;
                nplanes += 1;
            }
            disp = constrain(rest, &planes[..nplanes]);
        }
        p
    }

    /// Where the proxy starts this tick: carried by the object it touches, or pushed by an
    /// object that moved into it.
    fn start_position(&mut self, objects: &[ProxyObject]) -> DVec3 {
        match self.anchor {
            Anchor::Object(k) => {
                // Carried by the touched object, but never through another one: an object put
                // down on the table must not press the pad under it into the table.
                // Where blocked, the pad slides along the obstacle (out of the pinch between
                // the object and the table) instead of stopping, so it does not end up inside
                // the object that keeps moving.
                let mut p = self.last_world;
                let mut d = objects[k].pose.transform_point(self.local_pos) - p;
                let mut planes = [DVec3::ZERO; 3];
                let mut nplanes = 0usize;
                for _ in 0..self.params.max_iterations {
                    if d.length_squared() < 1e-30 {
                        break;
                    }
                    let Some(hit) = self.sweep_all_except(p, d, objects, Some(k)) else {
                        p += d;
                        break;
                    };
                    p += d * hit.t;
                    let n = self.hit_normal(p, &hit, objects);
                    p += n * self.params.skin;
                    if nplanes < 3 {
                        planes[nplanes] = n;
                        nplanes += 1;
                    }
                    d = constrain(d * (1.0 - hit.t), &planes[..nplanes]);
                }
                p
            }
            Anchor::World => {
                let mut p = self.local_pos;
                for o in objects {
                    if o.pose == o.prev_pose {
                        continue;
                    }
                    // Relative motion of the proxy in the object's frame over this tick.
                    let from = o.prev_pose.inverse_transform_point(self.last_world);
                    let to = o.pose.inverse_transform_point(p);
                    if let Some(hit) = o.bvh.sweep_sphere(from, to - from, self.params.radius) {
                        let touch = from + (to - from) * hit.t;
                        let n = o
                            .bvh
                            .closest_point(touch, f64::INFINITY, Some(hit.triangle))
                            .map_or(DVec3::ZERO, |c| (touch - c.point).normalize_or_zero());
                        p = o.pose.transform_point(touch + n * self.params.skin);
                    }
                }
                p
            }
        }
    }

    /// Places a fresh proxy at `h`, or just outside the surface if `h` is inside or too close.
    /// Iterated, because in a concave region pushing clear of one part of the surface can
    /// bring the sphere within reach of another.
    fn push_out(&mut self, h: DVec3, objects: &[ProxyObject]) -> DVec3 {
        let r = self.params.radius;
        let clear = r + self.params.skin;
        let mut p = h;
        for _ in 0..16 {
            let mut moved = false;
            for o in objects {
                let local = o.pose.inverse_transform_point(p);
                let Some(c) = o.bvh.closest_point(local, f64::INFINITY, None) else {
                    continue;
                };
                let sd = c.signed_distance(local);
                if sd < r {
                    let out = if sd > 0.0 {
                        c.point + (local - c.point) / c.distance * clear
                    } else {
                        c.point + c.normal * clear
                    };
                    p = o.pose.transform_point(out);
                    moved = true;
                }
            }
            if !moved {
                break;
            }
        }
        p
    }

    /// The pad friction against `object`: its own if the scene gave one, else the defaults.
    fn friction_of(&self, object: &ProxyObject) -> SurfaceFriction {
        object.friction.unwrap_or(SurfaceFriction {
            mu_static: self.params.mu_static,
            mu_dynamic: self.params.mu_dynamic,
            torsion: self.params.torsion,
        })
    }

    /// The friction-cone rule (Barbagli et al. 2004): with the reference `h` a depth δ below
    /// the tangent plane through the proxy at `p` (normal `n`), stick while the tangential
    /// offset is within μ·δ (μs from rest, μd while already sliding), else slide until it
    /// equals μd·δ. A reference above the plane releases the contact: go straight to it.
    fn friction_target(
        &self,
        p: DVec3,
        h: DVec3,
        n: DVec3,
        sliding: bool,
        fr: SurfaceFriction,
    ) -> (DVec3, bool) {
        let depth = (p - h).dot(n);
        if depth <= 0.0 {
            return (h, false);
        }
        let tangential = (h - p) + n * depth;
        let tl = tangential.length();
        let mu_stick = if sliding { fr.mu_dynamic } else { fr.mu_static };
        if tl <= mu_stick * depth {
            return (p, false);
        }
        let keep = fr.mu_dynamic * depth;
        (p + tangential * ((tl - keep) / tl), true)
    }

    fn sweep_all(&mut self, p: DVec3, disp: DVec3, objects: &[ProxyObject]) -> Option<Hit> {
        self.sweep_all_except(p, disp, objects, None)
    }

    fn sweep_all_except(
        &mut self,
        p: DVec3,
        disp: DVec3,
        objects: &[ProxyObject],
        skip: Option<usize>,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (k, o) in objects.iter().enumerate() {
            if skip == Some(k) {
                continue;
            }
            let lo = o.pose.inverse_transform_point(p);
            let ld = o.pose.inverse_transform_vector(disp);
            let r = self.params.radius;
            let seeds = self.seeds(k);
            let hood = self.hood(k, &o.bvh, lo, ld.length() + r);
            if let Some(h) = o.bvh.sweep_sphere_near(hood, lo, ld, r, &seeds)
                && best.as_ref().is_none_or(|b| h.t < b.t)
            {
                best = Some(Hit {
                    t: h.t,
                    object: k,
                    triangle: h.triangle,
                });
            }
        }
        if let Some(b) = &best {
            self.touched(b.object, b.triangle);
        }
        best
    }

    /// World-frame contact normal at a swept hit: from the touched point to the centre. At the
    /// first moment of contact the hit triangle is the closest one (all others are still at
    /// least a radius away), so no search is needed.
    fn hit_normal(&self, p: DVec3, hit: &Hit, objects: &[ProxyObject]) -> DVec3 {
        let o = &objects[hit.object];
        let local = o.pose.inverse_transform_point(p);
        let c = o.bvh.closest_point_on(hit.triangle, local);
        let n = (local - c.point).try_normalize().unwrap_or(c.normal);
        o.pose.transform_vector(n)
    }

    /// Closest surface point over all objects within `max_distance` of the centre `p`.
    fn nearest_contact(
        &mut self,
        p: DVec3,
        objects: &[ProxyObject],
        max_distance: f64,
    ) -> Option<NearestContact> {
        let mut best: Option<NearestContact> = None;
        let mut bound = max_distance;
        for (k, o) in objects.iter().enumerate() {
            let local = o.pose.inverse_transform_point(p);
            if o.bvh.bounds_distance(local) > bound {
                continue;
            }
            let hint = match self.anchor {
                Anchor::Object(a) if a == k => self.hint,
                _ => None,
            };
            let hood = self.hood(k, &o.bvh, local, bound);
            if let Some(c) = o.bvh.closest_point_near(hood, local, bound, hint) {
                bound = c.distance;
                let n_local = (local - c.point).try_normalize().unwrap_or(c.normal);
                best = Some(NearestContact {
                    object: k,
                    distance: c.distance,
                    normal: o.pose.transform_vector(n_local),
                    normal_local: n_local,
                    point: o.pose.transform_point(c.point),
                    triangle: c.triangle,
                });
            }
        }
        best
    }

    /// Decides the contact state, anchors the proxy, and applies torsional friction.
    fn finish(
        &mut self,
        p: DVec3,
        h: DVec3,
        reference_rot: DQuat,
        slid: bool,
        nearest: Option<NearestContact>,
        objects: &[ProxyObject],
    ) -> Pose {
        let r = self.params.radius;
        let prev_rot = match self.anchor {
            Anchor::World => self.local_rot,
            Anchor::Object(k) => objects[k].pose.rotation * self.local_rot,
        };
        let touching = nearest.filter(|c| {
            c.distance <= r + self.params.contact_margin && (p - h).dot(c.normal) > 0.0
        });
        self.last_world = p;
        match touching {
            None => {
                self.anchor = Anchor::World;
                self.local_pos = p;
                self.local_rot = reference_rot;
                self.contact = None;
                self.sliding = false;
                self.twisting = false;
                self.hint = None;
                Pose::new(reference_rot, p)
            }
            Some(c) => {
                let depth = (p - h).dot(c.normal);
                // Torsional friction: only the twist about the normal is resisted; swing
                // (rolling) follows the reference.
                let delta = reference_rot * prev_rot.inverse();
                let (twist, swing) = twist_swing(delta, c.normal);
                let fr = self.friction_of(&objects[c.object]);
                let mu = if self.twisting {
                    fr.mu_dynamic
                } else {
                    fr.mu_static
                };
                let limit_stick = fr.torsion * mu * depth / r;
                let limit_slip = fr.torsion * fr.mu_dynamic * depth / r;
                let (moved, twisting) = if twist.abs() <= limit_stick {
                    (0.0, false)
                } else {
                    (twist - limit_slip.copysign(twist), true)
                };
                let rot = (DQuat::from_axis_angle(c.normal, moved) * swing * prev_rot).normalize();
                let o = &objects[c.object];
                self.anchor = Anchor::Object(c.object);
                self.local_pos = o.pose.inverse_transform_point(p);
                self.local_rot = o.pose.rotation.inverse() * rot;
                self.local_normal = c.normal_local;
                self.hint = Some(c.triangle);
                self.touched(c.object, c.triangle);
                self.sliding = slid;
                self.twisting = twisting;
                self.contact = Some(ProxyContact {
                    object: c.object,
                    normal: c.normal,
                    point: c.point,
                    depth,
                    sliding: slid,
                    twisting,
                });
                Pose::new(rot, p)
            }
        }
    }
}

struct NearestContact {
    object: usize,
    distance: f64,
    normal: DVec3,
    normal_local: DVec3,
    point: DVec3,
    triangle: u32,
}

/// Removes from `v` the parts that push into any constraint plane (collide-and-slide):
/// one plane → slide in it, two → slide along their crease, three → a corner, stop.
fn constrain(v: DVec3, planes: &[DVec3]) -> DVec3 {
    match planes {
        [] => v,
        [n] => {
            let d = v.dot(*n);
            if d < 0.0 { v - *n * d } else { v }
        }
        [n0, n1] => {
            let v1 = constrain(v, &[*n1]);
            if v1.dot(*n0) >= 0.0 {
                return v1;
            }
            let v0 = constrain(v, &[*n0]);
            if v0.dot(*n1) >= 0.0 {
                return v0;
            }
            let crease = n0.cross(*n1);
            match crease.try_normalize() {
                Some(c) => c * v.dot(c),
                None => constrain(v, &[*n0]),
            }
        }
        _ => {
            let v2 = constrain(v, &planes[..2]);
            if planes.iter().all(|n| v2.dot(*n) >= -1e-15) {
                v2
            } else {
                DVec3::ZERO
            }
        }
    }
}

/// Deepest penetration of a sphere of radius `r` at world position `p` into any object
/// (0 when clear). On a closed mesh a centre inside counts its full depth; an open mesh has
/// no inside, so there it is the overlap with the surface. For tests and benchmarks, not the
/// real-time path.
pub fn penetration_depth(p: DVec3, r: f64, objects: &[ProxyObject]) -> f64 {
    objects
        .iter()
        .filter_map(|o| {
            let local = o.pose.inverse_transform_point(p);
            let closed = o.bvh.mesh().is_closed();
            o.bvh.closest_point(local, f64::INFINITY, None).map(|c| {
                if closed {
                    r - c.signed_distance(local)
                } else {
                    r - c.distance
                }
            })
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 10 cm cube centred on the origin, 12 triangles.
    fn cube_object() -> Vec<ProxyObject> {
        let mesh = crate::geom::shapes::boxed(DVec3::splat(0.05), 1).unwrap();
        assert_eq!(mesh.triangles.len(), 12);
        vec![ProxyObject::new(
            Arc::new(MeshBvh::build(mesh).unwrap()),
            Pose::IDENTITY,
        )]
    }

    fn at(p: DVec3) -> Pose {
        Pose::from_translation(p)
    }

    /// Brings a proxy into contact with the top face at (x, z), reference `depth` below.
    fn pressed(objects: &[ProxyObject], depth: f64) -> FingerProxy {
        let mut f = FingerProxy::new(ProxyParams::default());
        f.update(&at(DVec3::new(0.0, 0.06, 0.0)), objects);
        f.update(&at(DVec3::new(0.0, 0.055 - depth, 0.0)), objects);
        assert!(f.contact().is_some());
        f
    }

    #[test]
    fn proxy_rests_on_the_surface_with_the_reference_inside() {
        let objects = cube_object();
        let f = pressed(&objects, 0.01);
        let p = f.pose(&objects).translation;
        assert!((p.y - 0.055).abs() < 1e-6, "{p:?}");
        assert!(penetration_depth(p, 0.005, &objects) <= 1e-9);
        let c = f.contact().unwrap();
        assert!((c.normal - DVec3::Y).length() < 1e-9);
        assert!((c.depth - 0.01).abs() < 1e-6);
    }

    #[test]
    fn sticks_inside_the_static_cone_and_slides_to_the_dynamic_boundary() {
        let objects = cube_object();
        let depth = 0.01;
        let mut f = pressed(&objects, depth);
        let p0 = f.pose(&objects).translation;
        // Tangential offset 0.45·depth < μs·depth: no motion at all.
        let h = DVec3::new(0.45 * depth, 0.055 - depth, 0.0);
        let p1 = f.update(&at(h), &objects).translation;
        assert!((p1 - p0).length() < 1e-12, "moved {:?}", p1 - p0);
        assert!(!f.contact().unwrap().sliding);
        // 0.8·depth > μs·depth: slides until the offset is μd·depth (angle atan μd).
        let h = DVec3::new(0.8 * depth, 0.055 - depth, 0.0);
        let p2 = f.update(&at(h), &objects).translation;
        let rel = p2 - h;
        let angle = rel.cross(DVec3::Y).length().atan2(rel.dot(DVec3::Y));
        assert!((angle - 0.4f64.atan()).abs() < 1e-6, "angle {angle}");
        assert!(f.contact().unwrap().sliding);
    }

    #[test]
    fn an_objects_own_friction_overrides_the_defaults() {
        let mut objects = cube_object();
        objects[0].friction = Some(SurfaceFriction {
            mu_static: 0.1,
            mu_dynamic: 0.05,
            torsion: 0.5,
        });
        let depth = 0.01;
        let mut f = pressed(&objects, depth);
        // 0.45·depth is inside the default cone (μs 0.5) but outside this slippery one.
        let h = DVec3::new(0.45 * depth, 0.055 - depth, 0.0);
        let p = f.update(&at(h), &objects).translation;
        let rel = p - h;
        let angle = rel.cross(DVec3::Y).length().atan2(rel.dot(DVec3::Y));
        assert!((angle - 0.05f64.atan()).abs() < 1e-6, "angle {angle}");
    }

    #[test]
    fn fast_motion_through_the_object_never_penetrates() {
        let objects = cube_object();
        let mut f = FingerProxy::new(ProxyParams::default());
        f.update(&at(DVec3::new(0.01, 0.2, 0.0)), &objects);
        // One tick straight through the whole cube and out the other side.
        let p = f
            .update(&at(DVec3::new(0.01, -0.2, 0.0)), &objects)
            .translation;
        assert!(penetration_depth(p, 0.005, &objects) <= 1e-9);
        assert!(p.y > 0.05, "proxy tunnelled to {p:?}");
    }

    #[test]
    fn twist_is_bounded_by_the_torsional_limit() {
        let objects = cube_object();
        let depth = 0.01;
        let mut f = pressed(&objects, depth);
        let params = *f.params();
        let h = DVec3::new(0.0, 0.055 - depth, 0.0);
        for angle in [0.1f64, 0.5, 1.0] {
            let reference = Pose::new(DQuat::from_rotation_y(angle), h);
            let pose = f.update(&reference, &objects);
            let (twist, _) = twist_swing(reference.rotation * pose.rotation.inverse(), DVec3::Y);
            let c = f.contact().unwrap();
            let limit = params.torsion * params.mu_static * c.depth / params.radius;
            assert!(twist.abs() <= limit + 1e-9, "twist {twist} > {limit}");
        }
    }

    #[test]
    fn a_moving_object_carries_the_stuck_proxy() {
        let mut objects = cube_object();
        let depth = 0.01;
        let mut f = pressed(&objects, depth);
        let shift = DVec3::new(0.002, 0.0, 0.0);
        objects[0].set_pose(Pose::from_translation(shift));
        let h = DVec3::new(0.0, 0.055 - depth, 0.0);
        let p = f.update(&at(h), &objects).translation;
        // The reference stayed put, the surface moved 2 mm under it: within the static cone
        // (2 mm < 0.5·10 mm), so the pad moves with the surface.
        assert!((p.x - 0.002).abs() < 1e-9, "{p:?}");
    }
}
