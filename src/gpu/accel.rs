//! The driver's acceleration structure for `HAS_RAY_QUERY`: one box per bounded primitive before the triangles, the triangles as triangles, one TLAS.

use super::{GpuContext, GpuError};
use std::time::{Duration, Instant};
use wgpu::util::DeviceExt;

/// A built TLAS and what it instances.
pub struct Accel {
    pub tlas: wgpu::Tlas,
    /// The bottom levels and their inputs, alive as long as the TLAS that instances them.
    _blases: Vec<wgpu::Blas>,
    _inputs: [Option<wgpu::Buffer>; 2],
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
    pub fn build(
        ctx: &GpuContext,
        aabbs: &[[f32; 6]],
        triangles: Option<(&wgpu::Buffer, usize, &[u32])>,
    ) -> Result<Accel, GpuError> {
        let start = Instant::now();
        let device = &ctx.device;
        let n_triangles = triangles.map_or(0, |t| t.1);
        let indices = triangles.map(|t| t.2).filter(|i| !i.is_empty()).map(|i| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("accel triangle corners"),
                contents: bytemuck::cast_slice(i),
                usage: wgpu::BufferUsages::BLAS_INPUT,
            })
        });
        let n_indices = triangles.map_or(0, |t| t.2.len());
        let triangles = triangles.map(|t| t.0);
        let limit = ctx.limits().max_blas_primitive_count as usize;
        for (field, n) in [("boxes of the acceleration structure", aabbs.len()), ("triangles", n_triangles)] {
            if n > limit {
                let limit = format!("primitives in one bottom-level structure; the adapter allows {limit}");
                return Err(GpuError::TooLarge { field, value: n as u64, limit });
            }
        }
        let box_size = wgpu::BlasAABBGeometrySizeDescriptor {
            primitive_count: aabbs.len() as u32,
            flags: wgpu::AccelerationStructureGeometryFlags::OPAQUE,
        };
        // Not opaque: each triangle the driver's test finds comes back as a candidate, so the
        // kernel can refuse the one a ray leaves.
        let tri_size = wgpu::BlasTriangleGeometrySizeDescriptor {
            vertex_format: wgpu::VertexFormat::Float32x3,
            vertex_count: 3 * n_triangles as u32,
            index_format: Some(wgpu::IndexFormat::Uint32),
            index_count: Some(n_indices as u32),
            flags: wgpu::AccelerationStructureGeometryFlags::empty(),
        };
        let boxes = (!aabbs.is_empty()).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("accel boxes"),
                contents: bytemuck::cast_slice(aabbs),
                usage: wgpu::BufferUsages::BLAS_INPUT,
            })
        });
        let box_blas = boxes.as_ref().map(|_| {
            device
                .create_blas(&blas_descriptor(), wgpu::BlasGeometrySizeDescriptors::AABBs { descriptors: vec![box_size.clone()] })
        });
        let tri_blas = triangles.filter(|_| indices.is_some()).map(|_| {
            device.create_blas(
                &blas_descriptor(),
                wgpu::BlasGeometrySizeDescriptors::Triangles { descriptors: vec![tri_size.clone()] },
            )
        });
        let mut entries = Vec::new();
        if let (Some(blas), Some(buf)) = (&box_blas, &boxes) {
            let geometry = wgpu::BlasAabbGeometry { size: &box_size, aabb_buffer: buf, stride: BOX_STRIDE, primitive_offset: 0 };
            entries.push(wgpu::BlasBuildEntry { blas, geometry: wgpu::BlasGeometries::AabbGeometries(vec![geometry]) });
        }
        if let (Some(blas), Some(buf), Some(index_buffer)) = (&tri_blas, triangles, &indices) {
            let geometry = wgpu::BlasTriangleGeometry {
                size: &tri_size,
                vertex_buffer: buf,
                first_vertex: 0,
                vertex_stride: VERTEX_STRIDE,
                index_buffer: Some(index_buffer),
                first_index: Some(0),
                transform_buffer: None,
                transform_buffer_offset: None,
            };
            entries.push(wgpu::BlasBuildEntry { blas, geometry: wgpu::BlasGeometries::TriangleGeometries(vec![geometry]) });
        }
        let instanced: Vec<&wgpu::Blas> = box_blas.iter().chain(&tri_blas).collect();
        let tlas = super::render::scoped(ctx, || {
            let mut tlas = device.create_tlas(&wgpu::CreateTlasDescriptor {
                label: Some("gpurt"),
                flags: wgpu::AccelerationStructureFlags::PREFER_FAST_TRACE,
                update_mode: wgpu::AccelerationStructureUpdateMode::Build,
                max_instances: instanced.len().max(1) as u32,
            });
            for (i, blas) in instanced.iter().enumerate() {
                tlas[i] = Some(wgpu::TlasInstance::new(blas, IDENTITY, 0, 0xff));
            }
            let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("accel") });
            encoder.build_acceleration_structures(entries.iter(), [&tlas]);
            (tlas, ctx.queue.submit([encoder.finish()]))
        })?;
        drop(entries);
        let blases: Vec<wgpu::Blas> = box_blas.into_iter().chain(tri_blas).collect();
        let (tlas, index) = tlas;
        super::render::wait_for(ctx, index)?;
        Ok(Accel { tlas, _blases: blases, _inputs: [boxes, indices], build_time: start.elapsed() })
    }

    /// A TLAS with no instances, for the warm-up dispatch (no invocation traces a ray).
    pub fn empty(ctx: &GpuContext) -> Result<Accel, GpuError> {
        Accel::build(ctx, &[], None)
    }
}
