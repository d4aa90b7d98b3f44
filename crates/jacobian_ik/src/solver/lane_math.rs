//! The arithmetic of the limb kernel (`limb_kernel`), written once for one limb (`f32`) and for
//! four side by side (`Vec4`): lane-by-lane operations, the transcendentals (polynomials
//! written once for both), vectors and quaternions of lanes. Each lane does the
//! same IEEE operations in the same order as one `f32` does, so a lane's result is the single
//! one to the bit.

use core::ops::{Add, Div, Mul, Neg, Sub};

use glam::{BVec4A, Quat, Vec3, Vec4};

use super::rules::LaneMath;
use crate::joint::half_angle_polynomials;

/// The kernel's arithmetic beyond the solve loop's: full lane-by-lane operations, square roots
/// and the transcendentals, each the same per lane as on one `f32`.
pub(crate) trait LimbMath:
    LaneMath
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// One value per lane, `lane(i)` for lane `i`.
    fn from_lanes(lane: impl Fn(usize) -> f32) -> Self;
    /// Lane `i`'s value.
    fn lane(self, i: usize) -> f32;
    /// Whether `mask` holds in lane `i`.
    fn holds(mask: Self::Mask, i: usize) -> bool;
    /// `self <= other`.
    fn le(self, other: Self) -> Self::Mask;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// `atan2(self, x)` (not both 0), written once for both: the octant's ratio `t ≤ 1`, moved
    /// below `tan(π/8)` by `atan t = π/4 + atan((t − 1)/(t + 1))`, Cephes' odd polynomial for
    /// `atan` there, and the octant's turn. Within 3e-7 rad of the exact value (see the tests).
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        use core::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
        let zero = Self::splat(0.0);
        let (across, along) = (self.abs(), x.abs());
        let steep = across.gt(along);
        let t = Self::select(steep, along, across) / Self::select(steep, across, along);
        let far = t.gt(Self::splat(0.414_213_57));
        let one = Self::splat(1.0);
        let r = Self::select(far, (t - one) / (t + one), t);
        let z = r * r;
        let poly = (((z * 8.053_744_5e-2 - Self::splat(1.387_768_6e-1)) * z
            + Self::splat(1.997_771_1e-1))
            * z
            - Self::splat(3.333_295e-1))
            * z;
        let octant = poly * r + r + Self::select(far, Self::splat(FRAC_PI_4), zero);
        let turned = Self::select(steep, Self::splat(FRAC_PI_2) - octant, octant);
        let behind = Self::select(x.lt(zero), Self::splat(PI) - turned, turned);
        Self::select(self.lt(zero), -behind, behind)
    }
    /// `acos(self)` of a cosine within `[-1, 1]`: `atan2(√((1 − c)(1 + c)), c)`.
    #[inline(always)]
    fn acos(self) -> Self {
        let one = Self::splat(1.0);
        ((one - self) * (one + self)).sqrt().atan2(self)
    }
    /// `sin` and `cos` of `self`: the shared polynomials within `±π/2` (a half-angle's range,
    /// see [`half_angle_sin_cos`](crate::half_angle_sin_cos)), libm's beyond.
    fn sin_cos(self) -> (Self, Self);
}

impl LimbMath for f32 {
    #[inline(always)]
    fn from_lanes(lane: impl Fn(usize) -> f32) -> Self {
        lane(0)
    }
    #[inline(always)]
    fn lane(self, _: usize) -> f32 {
        self
    }
    #[inline(always)]
    fn holds(mask: bool, _: usize) -> bool {
        mask
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        if self.abs() > core::f32::consts::FRAC_PI_2 {
            (self.sin(), self.cos())
        } else {
            half_angle_polynomials(self)
        }
    }
}

impl LimbMath for Vec4 {
    #[inline(always)]
    fn from_lanes(lane: impl Fn(usize) -> f32) -> Self {
        Vec4::new(lane(0), lane(1), lane(2), lane(3))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f32 {
        self[i]
    }
    #[inline(always)]
    fn holds(mask: BVec4A, i: usize) -> bool {
        mask.test(i)
    }
    #[inline(always)]
    fn le(self, other: Self) -> BVec4A {
        self.cmple(other)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Vec4::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Vec4::abs(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (sin, cos) = half_angle_polynomials(self);
        let wide = self.abs().cmpgt(Vec4::splat(core::f32::consts::FRAC_PI_2));
        if !wide.any() {
            return (sin, cos);
        }
        (
            Vec4::select(wide, self.map(f32::sin), sin),
            Vec4::select(wide, self.map(f32::cos), cos),
        )
    }
}

/// A vector of lanes.
#[derive(Clone, Copy)]
pub(super) struct V3<T> {
    pub(super) x: T,
    pub(super) y: T,
    pub(super) z: T,
}

impl<T: LimbMath> V3<T> {
    /// One vector per lane: `field` of lane `i`'s item.
    pub(super) fn gather<J>(lanes: &[J], field: impl Fn(&J) -> Vec3) -> Self {
        Self {
            x: T::from_lanes(|i| field(&lanes[i]).x),
            y: T::from_lanes(|i| field(&lanes[i]).y),
            z: T::from_lanes(|i| field(&lanes[i]).z),
        }
    }
    #[inline(always)]
    pub(super) fn add(self, o: Self) -> Self {
        Self {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
    #[inline(always)]
    pub(super) fn sub(self, o: Self) -> Self {
        Self {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
    #[inline(always)]
    pub(super) fn scale(self, k: T) -> Self {
        Self {
            x: self.x * k,
            y: self.y * k,
            z: self.z * k,
        }
    }
    #[inline(always)]
    pub(super) fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    pub(super) fn cross(self, o: Self) -> Self {
        Self {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }
    #[inline(always)]
    pub(super) fn length(self) -> T {
        self.dot(self).sqrt()
    }
    /// `if mask { a } else { b }`, lane by lane.
    #[inline(always)]
    pub(super) fn select(mask: T::Mask, a: Self, b: Self) -> Self {
        Self {
            x: T::select(mask, a.x, b.x),
            y: T::select(mask, a.y, b.y),
            z: T::select(mask, a.z, b.z),
        }
    }
    /// `self` without its component along the unit `line`.
    #[inline(always)]
    pub(super) fn off(self, line: Self) -> Self {
        self.sub(line.scale(self.dot(line)))
    }
    pub(super) fn lane(&self, i: usize) -> Vec3 {
        Vec3::new(self.x.lane(i), self.y.lane(i), self.z.lane(i))
    }
}

/// A quaternion of lanes.
#[derive(Clone, Copy)]
pub(super) struct Q<T> {
    pub(super) v: V3<T>,
    pub(super) w: T,
}

impl<T: LimbMath> Q<T> {
    /// One quaternion per lane: `field` of lane `i`'s item.
    pub(super) fn gather<J>(lanes: &[J], field: impl Fn(&J) -> Quat) -> Self {
        Self {
            v: V3::gather(lanes, |job| field(job).xyz()),
            w: T::from_lanes(|i| field(&lanes[i]).w),
        }
    }
    /// `if mask { a } else { b }`, lane by lane.
    #[inline(always)]
    pub(super) fn select(mask: T::Mask, a: Self, b: Self) -> Self {
        Self {
            v: V3::select(mask, a.v, b.v),
            w: T::select(mask, a.w, b.w),
        }
    }
    /// The rotation by `angle` about the unit `axis`.
    #[inline(always)]
    pub(super) fn from_axis_angle(axis: V3<T>, angle: T) -> Self {
        let (sin, cos) = (angle * 0.5).sin_cos();
        Self {
            v: axis.scale(sin),
            w: cos,
        }
    }
    /// The shortest rotation taking the unit vector `from` onto the unit `to`, without an angle:
    /// with `h = from + to` (whose length is `2 cos(φ/2)` for an arc of `φ`), the quaternion
    /// `(from × h, h · h / 2)` normalized. Unlike the usual `(from × to, 1 + from · to)`, whose
    /// `1 + from · to` is all rounding near π, it keeps its precision at every angle. Also
    /// whether the two are not opposite (within `10⁻⁶`, where the arc's axis is undefined).
    #[inline(always)]
    pub(super) fn arc(from: V3<T>, to: V3<T>) -> (Self, T::Mask) {
        let half = from.add(to);
        let square = half.dot(half);
        let arc = Self {
            v: from.cross(half),
            w: square * 0.5,
        };
        (arc.normalize(), square.gt(T::splat(1e-12)))
    }
    /// `self · other` (Hamilton's product: `other` first, then `self`).
    #[inline(always)]
    pub(super) fn mul(self, o: Self) -> Self {
        let (a, b) = (self.v, o.v);
        Self {
            v: b.scale(self.w).add(a.scale(o.w)).add(a.cross(b)),
            w: self.w * o.w - a.dot(b),
        }
    }
    #[inline(always)]
    pub(super) fn conjugate(self) -> Self {
        Self {
            v: self.v.scale(T::splat(-1.0)),
            w: self.w,
        }
    }
    #[inline(always)]
    pub(super) fn dot(self, o: Self) -> T {
        self.v.dot(o.v) + self.w * o.w
    }
    #[inline(always)]
    pub(super) fn normalize(self) -> Self {
        let scale = T::splat(1.0) / self.dot(self).sqrt();
        Self {
            v: self.v.scale(scale),
            w: self.w * scale,
        }
    }
    /// `v` turned by the unit quaternion `self`.
    #[inline(always)]
    pub(super) fn rotate(self, v: V3<T>) -> V3<T> {
        let t = self.v.cross(v).scale(T::splat(2.0));
        v.add(t.scale(self.w)).add(self.v.cross(t))
    }
    pub(super) fn lane(&self, i: usize) -> Quat {
        let v = self.v.lane(i);
        Quat::from_xyzw(v.x, v.y, v.z, self.w.lane(i))
    }
}

/// [`wrap_angle`](crate::wrap_angle) of angles within `±3π` (one turn at most), and whether the
/// angle was: beyond, the limb leaves the kernel.
#[inline(always)]
pub(super) fn wrap<T: LimbMath>(angle: T) -> (T, T::Mask) {
    use core::f32::consts::PI;
    let turn = T::splat(2.0 * PI);
    let wrapped = T::select(
        angle.gt(T::splat(PI)),
        angle - turn,
        T::select(angle.lt(T::splat(-PI)), angle + turn, angle),
    );
    (wrapped, angle.abs().le(T::splat(3.0 * PI)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v3(v: Vec3) -> V3<f32> {
        V3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }

    /// The shared `atan2` and `acos` against `f64`'s, over every octant and near the axes.
    #[test]
    fn the_shared_arctangent_is_within_a_few_roundings() {
        let mut seed = 3u32;
        let mut uniform = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32
        };
        let (mut worst_atan, mut worst_acos) = (0.0f64, 0.0f64);
        for case in 0..20_000 {
            let scale = 10f32.powf(-3.0 + 6.0 * uniform());
            let (mut y, mut x) = ((uniform() - 0.5) * scale, (uniform() - 0.5) * scale);
            match case % 5 {
                0 => y *= 1e-4,
                1 => x *= 1e-4,
                _ => {}
            }
            let exact = f64::from(y).atan2(f64::from(x));
            worst_atan = worst_atan.max((f64::from(LimbMath::atan2(y, x)) - exact).abs());
            let c = 2.0 * uniform() - 1.0;
            let c = if case % 7 == 0 {
                c.signum() * (1.0 - 1e-6 * uniform())
            } else {
                c
            };
            let exact = f64::from(c).acos();
            worst_acos = worst_acos.max((f64::from(LimbMath::acos(c)) - exact).abs());
        }
        // Measured: 2.5e-7 and 2.6e-7 rad (π itself rounds by 8.7e-8 in `f32`).
        assert!(worst_atan < 3e-7, "atan2 off by {worst_atan}");
        assert!(worst_acos < 3e-7, "acos off by {worst_acos}");
    }

    /// The angle-free arc takes `from` onto `to` at every angle, near 0 and near π included
    /// (where the half-way quaternion `(from × to, 1 + from · to)` loses its precision), and
    /// says so only of vectors not opposite.
    #[test]
    fn the_arc_takes_from_onto_to_at_every_angle() {
        let mut seed = 5u32;
        let mut uniform = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32
        };
        let mut worst = 0.0f32;
        for case in 0..3_000 {
            let from = Vec3::new(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5).normalize();
            let across = from.any_orthonormal_vector();
            let angle = match case % 3 {
                0 => 10f32.powf(-6.0 + 4.0 * uniform()),
                1 => core::f32::consts::PI - 10f32.powf(-5.0 + 3.0 * uniform()),
                _ => core::f32::consts::PI * uniform(),
            };
            let to = (Quat::from_axis_angle(across, angle) * from).normalize();
            let (arc, apart) = Q::arc(v3(from), v3(to));
            assert!(apart, "case {case}: {angle} rad apart");
            let image = arc.rotate(v3(from)).lane(0);
            worst = worst.max(image.distance(to));
        }
        // Measured: 7.3e-7 (from and to are unit to rounding).
        assert!(worst < 2e-6, "{worst}");
        let (_, apart) = Q::arc(v3(Vec3::X), v3(Vec3::NEG_X));
        assert!(!apart);
    }
}
