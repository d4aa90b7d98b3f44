//! The arithmetic of the limb kernel (`limb_kernel`), written once for one limb (`f32`) and for
//! four side by side (`Vec4`): lane-by-lane operations, the transcendentals (libm's own calls
//! per lane, or the shared polynomials), vectors and quaternions of lanes. Each lane does the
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
    /// libm's `atan2(self, x)`.
    fn atan2(self, x: Self) -> Self;
    /// libm's `acos`.
    fn acos(self) -> Self;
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
    fn atan2(self, x: Self) -> Self {
        f32::atan2(self, x)
    }
    #[inline(always)]
    fn acos(self) -> Self {
        f32::acos(self)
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
    fn atan2(self, x: Self) -> Self {
        Vec4::new(
            self.x.atan2(x.x),
            self.y.atan2(x.y),
            self.z.atan2(x.z),
            self.w.atan2(x.w),
        )
    }
    #[inline(always)]
    fn acos(self) -> Self {
        self.map(f32::acos)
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
    /// The rotation by `angle` about the unit `axis`.
    #[inline(always)]
    pub(super) fn from_axis_angle(axis: V3<T>, angle: T) -> Self {
        let (sin, cos) = (angle * 0.5).sin_cos();
        Self {
            v: axis.scale(sin),
            w: cos,
        }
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
