//! Twins of the generated kinds.wgsl (`scene::kinds::wgsl_prelude`): where each primitive kind lies in the primitive index.

use super::Reference;
use crate::scene::kinds::Kind;

impl Reference<'_> {
    /// Twin of `first_sphere_ix` (kinds.wgsl).
    pub(super) fn first_sphere_ix(&self) -> u32 {
        self.prep.ranges.first(Kind::Sphere)
    }

    /// Twin of `end_sphere_ix` (kinds.wgsl).
    pub(super) fn end_sphere_ix(&self) -> u32 {
        self.prep.ranges.end(Kind::Sphere)
    }

    /// Twin of `first_polygon_ix` (kinds.wgsl).
    pub(super) fn first_polygon_ix(&self) -> u32 {
        self.prep.ranges.first(Kind::Polygon)
    }

    /// Twin of `end_polygon_ix` (kinds.wgsl).
    pub(super) fn end_polygon_ix(&self) -> u32 {
        self.prep.ranges.end(Kind::Polygon)
    }

    /// Twin of `first_disc_ix` (kinds.wgsl).
    pub(super) fn first_disc_ix(&self) -> u32 {
        self.prep.ranges.first(Kind::Disc)
    }

    /// Twin of `end_disc_ix` (kinds.wgsl).
    pub(super) fn end_disc_ix(&self) -> u32 {
        self.prep.ranges.end(Kind::Disc)
    }

    /// Twin of `first_box_ix` (kinds.wgsl).
    pub(super) fn first_box_ix(&self) -> u32 {
        self.prep.ranges.first(Kind::Box)
    }

    /// Twin of `end_box_ix` (kinds.wgsl).
    pub(super) fn end_box_ix(&self) -> u32 {
        self.prep.ranges.end(Kind::Box)
    }

    /// Twin of `first_cylinder_ix` (kinds.wgsl).
    pub(super) fn first_cylinder_ix(&self) -> u32 {
        self.prep.ranges.first(Kind::Cylinder)
    }

    /// Twin of `end_cylinder_ix` (kinds.wgsl).
    pub(super) fn end_cylinder_ix(&self) -> u32 {
        self.prep.ranges.end(Kind::Cylinder)
    }

    /// Twin of `first_triangle_ix` (kinds.wgsl).
    pub(super) fn first_triangle_ix(&self) -> u32 {
        self.prep.ranges.first(Kind::Triangle)
    }

    /// Twin of `end_triangle_ix` (kinds.wgsl). Unused: the planes after the triangles are told
    /// apart by their first index.
    #[allow(dead_code)]
    pub(super) fn end_triangle_ix(&self) -> u32 {
        self.prep.ranges.end(Kind::Triangle)
    }

    /// Twin of `first_plane_ix` (kinds.wgsl).
    pub(super) fn first_plane_ix(&self) -> u32 {
        self.prep.ranges.first(Kind::Plane)
    }

    /// Twin of `end_plane_ix` (kinds.wgsl). Unused: the kernel and the reference test indices
    /// against the ends of the kinds before the last.
    #[allow(dead_code)]
    pub(super) fn end_plane_ix(&self) -> u32 {
        self.prep.ranges.end(Kind::Plane)
    }
}
