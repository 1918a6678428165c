//! The driver's acceleration structure for `HAS_RAY_QUERY`: one box per bounded primitive before the triangles, the world's triangles as triangles, a bottom level per shared mesh, one TLAS over them and the instances.

use super::{GpuContext, GpuError};
use crate::encode::AccelInstances;
use std::time::{Duration, Instant};
use wgpu::util::DeviceExt;

/// A built TLAS and what it instances.
pub struct Accel {
    pub tlas: wgpu::Tlas,
    /// The bottom levels, alive as long as the TLAS that instances them.
    _levels: Vec<Level>,
    _meshes: Vec<Option<Level>>,
    /// Host time from recording the build to the device finishing it. (wgpu 30 does not
    /// report the driver's structures' sizes.)
    pub build_time: Duration,
}

/// The identity as a TLAS instance's 3×4 row-major transform: the scene is uploaded
/// camera-relative already, in the kernel's frame.
const IDENTITY: [f32; 12] = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0];

/// Bytes per box: min xyz, max xyz (`Encoded::aabbs`).
const BOX_STRIDE: u64 = 24;

/// A triangle's corners in the kernel's `Triangle` (v0, v1, v2 at 16-byte steps, each followed by
/// a u32 the driver does not read): the triangle buffer is the BLAS's vertex buffer as it is.
const VERTEX_STRIDE: u64 = 16;

fn blas_descriptor() -> wgpu::CreateBlasDescriptor<'static> {
    wgpu::CreateBlasDescriptor {
        label: Some("gpurt"),
        flags: wgpu::AccelerationStructureFlags::PREFER_FAST_TRACE,
        update_mode: wgpu::AccelerationStructureUpdateMode::Build,
    }
}

impl Accel {
    /// Builds the structure over `aabbs` (`Encoded::aabbs`) and `triangles`: the kernel's triangle
    /// buffer (created with `BLAS_INPUT`), how many it holds, and their corners' indices in the
    /// order to build in (`Encoded::accel_indices`); waits for it, so its time is apart from the
    /// trace's.
    ///
    /// The world's levels are instanced with custom data 0 at the identity; instance i of
    /// `instanced` with i + 1 (what `query_trace` reads) at its transform, over its mesh's level.
    pub fn build(
        ctx: &GpuContext,
        aabbs: &[[f32; 6]],
        triangles: Option<(&wgpu::Buffer, usize, &[u32])>,
        instanced: &AccelInstances,
    ) -> Result<Accel, GpuError> {
        let start = Instant::now();
        let n_triangles = triangles.map_or(0, |t| t.1);
        check_limits(ctx, aabbs.len(), n_triangles)?;
        let device = &ctx.device;
        let levels: Vec<Level> =
            [Level::boxes(device, aabbs), triangles.and_then(|(_, n, indices)| Level::triangles(device, n, indices))]
                .into_iter()
                .flatten()
                .collect();
        // Every shared mesh's level (an empty mesh's is None: its instances are left out).
        let meshes: Vec<Option<Level>> =
            instanced.meshes.iter().map(|indices| Level::triangles(device, n_triangles, indices)).collect();
        let placed: Vec<(&Level, [f32; 12], u32)> = instanced
            .instances
            .iter()
            .enumerate()
            .filter_map(|(i, (mesh, xf))| meshes[*mesh].as_ref().map(|level| (level, *xf, i as u32 + 1)))
            .collect();
        let n_instances = levels.len() + placed.len();
        let max = ctx.limits().max_tlas_instance_count as usize;
        if n_instances > max {
            let limit = format!("at most {max} in the driver's top-level structure (--accel software has no such limit)");
            return Err(GpuError::TooLarge { field: "instances", value: n_instances as u64, limit });
        }
        let vertices = triangles.map(|t| t.0);
        let (tlas, index) = super::render::scoped(ctx, || {
            let mut tlas = device.create_tlas(&wgpu::CreateTlasDescriptor {
                label: Some("gpurt"),
                flags: wgpu::AccelerationStructureFlags::PREFER_FAST_TRACE,
                update_mode: wgpu::AccelerationStructureUpdateMode::Build,
                max_instances: n_instances.max(1) as u32,
            });
            for (i, level) in levels.iter().enumerate() {
                tlas[i] = Some(wgpu::TlasInstance::new(&level.blas, IDENTITY, 0, 0xff));
            }
            for (k, (level, xf, custom)) in placed.iter().enumerate() {
                tlas[levels.len() + k] = Some(wgpu::TlasInstance::new(&level.blas, *xf, *custom, 0xff));
            }
            let entries: Vec<wgpu::BlasBuildEntry> =
                levels.iter().chain(meshes.iter().flatten()).filter_map(|l| l.entry(vertices)).collect();
            let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("accel") });
            encoder.build_acceleration_structures(entries.iter(), [&tlas]);
            (tlas, ctx.queue.submit([encoder.finish()]))
        })?;
        super::render::wait_for(ctx, index)?;
        Ok(Accel { tlas, _levels: levels, _meshes: meshes, build_time: start.elapsed() })
    }

    /// A TLAS with no instances, for the warm-up dispatch (no invocation traces a ray).
    pub fn empty(ctx: &GpuContext) -> Result<Accel, GpuError> {
        Accel::build(ctx, &[], None, &AccelInstances::default())
    }
}

/// Refuses more boxes or triangles than one bottom level may hold on this device.
fn check_limits(ctx: &GpuContext, n_boxes: usize, n_triangles: usize) -> Result<(), GpuError> {
    let limit = ctx.limits().max_blas_primitive_count as usize;
    for (field, n) in [("boxes of the acceleration structure", n_boxes), ("triangles", n_triangles)] {
        if n > limit {
            let limit = format!("primitives in one bottom-level structure; the adapter allows {limit}");
            return Err(GpuError::TooLarge { field, value: n as u64, limit });
        }
    }
    Ok(())
}

/// One bottom level, the buffer its build reads (the boxes, or the triangles' corner indices)
/// and its geometry's size.
struct Level {
    blas: wgpu::Blas,
    input: wgpu::Buffer,
    size: LevelSize,
}

enum LevelSize {
    Boxes(wgpu::BlasAABBGeometrySizeDescriptor),
    Triangles(wgpu::BlasTriangleGeometrySizeDescriptor),
}

fn input_buffer(device: &wgpu::Device, label: &str, contents: &[u8]) -> wgpu::Buffer {
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents,
        usage: wgpu::BufferUsages::BLAS_INPUT,
    })
}

impl Level {
    /// The procedural level of `aabbs` (None without any).
    fn boxes(device: &wgpu::Device, aabbs: &[[f32; 6]]) -> Option<Level> {
        if aabbs.is_empty() {
            return None;
        }
        let size = wgpu::BlasAABBGeometrySizeDescriptor {
            primitive_count: aabbs.len() as u32,
            flags: wgpu::AccelerationStructureGeometryFlags::OPAQUE,
        };
        let descriptors = vec![size.clone()];
        let blas = device.create_blas(&blas_descriptor(), wgpu::BlasGeometrySizeDescriptors::AABBs { descriptors });
        Some(Level {
            blas,
            input: input_buffer(device, "accel boxes", bytemuck::cast_slice(aabbs)),
            size: LevelSize::Boxes(size),
        })
    }

    /// The triangle level over the `n_triangles` of the triangle buffer, built in the order of
    /// `indices` (None without any). Not opaque: each triangle the driver's test finds comes
    /// back as a candidate, so the kernel can refuse the one a ray leaves.
    fn triangles(device: &wgpu::Device, n_triangles: usize, indices: &[u32]) -> Option<Level> {
        if indices.is_empty() {
            return None;
        }
        let size = wgpu::BlasTriangleGeometrySizeDescriptor {
            vertex_format: wgpu::VertexFormat::Float32x3,
            vertex_count: 3 * n_triangles as u32,
            index_format: Some(wgpu::IndexFormat::Uint32),
            index_count: Some(indices.len() as u32),
            flags: wgpu::AccelerationStructureGeometryFlags::empty(),
        };
        let descriptors = vec![size.clone()];
        let blas = device.create_blas(&blas_descriptor(), wgpu::BlasGeometrySizeDescriptors::Triangles { descriptors });
        let input = input_buffer(device, "accel triangle corners", bytemuck::cast_slice(indices));
        Some(Level { blas, input, size: LevelSize::Triangles(size) })
    }

    /// The build of this level (a triangle level reads its corners from `vertices`).
    fn entry<'a>(&'a self, vertices: Option<&'a wgpu::Buffer>) -> Option<wgpu::BlasBuildEntry<'a>> {
        let geometry = match &self.size {
            LevelSize::Boxes(size) => wgpu::BlasGeometries::AabbGeometries(vec![wgpu::BlasAabbGeometry {
                size,
                aabb_buffer: &self.input,
                stride: BOX_STRIDE,
                primitive_offset: 0,
            }]),
            LevelSize::Triangles(size) => wgpu::BlasGeometries::TriangleGeometries(vec![wgpu::BlasTriangleGeometry {
                size,
                vertex_buffer: vertices?,
                first_vertex: 0,
                vertex_stride: VERTEX_STRIDE,
                index_buffer: Some(&self.input),
                first_index: Some(0),
                transform_buffer: None,
                transform_buffer_offset: None,
            }]),
        };
        Some(wgpu::BlasBuildEntry { blas: &self.blas, geometry })
    }
}
