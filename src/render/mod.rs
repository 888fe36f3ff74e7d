//! The off-screen renderer (wgpu, no window): frames of a run as PNG images. [`gpu`] holds the
//! device, targets and read-back; [`camera`] the views; [`mesh`] the primitive meshes; [`scene`]
//! what a frame shows; [`frames`] the capture of a running loop (rendering and PNG encoding on
//! a worker thread); [`animate`] the captioned GIF of a run's frames (`--animate`). Render and
//! report read snapshots; they never drive the loop.
//!
//! Nothing here runs unless asked: a run without `--frames` never creates an adapter.

pub mod animate;
pub mod camera;
pub mod frames;
pub mod gpu;
pub mod mesh;
pub mod scene;

use std::path::Path;
use std::time::Instant;

use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt as _;

pub use camera::{parse_camera, Camera, CameraSpec, Preset};
pub use frames::FrameRecorder;
pub use gpu::Gpu;
pub use scene::{DrawList, MapCell, MapView, Snapshot};

use crate::robot::Chain;
use crate::{Error, Result};
use mesh::{LitVertex, OverlayVertex};

/// Default image size of `--frames` [px].
pub const DEFAULT_SIZE: (u32, u32) = (1280, 720);

/// The uniforms both shaders read (layout of `Globals` in `shaders/globals.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    light_dir: [f32; 4],
    viewport: [f32; 4],
}

/// A rendered frame: packed RGBA rows, top row first.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Image width [px].
    pub width: u32,
    /// Image height [px].
    pub height: u32,
    /// 4 bytes (R, G, B, A) per pixel, `width` pixels per row, rows top to bottom, no padding.
    pub rgba: Vec<u8>,
}

impl Frame {
    /// The pixel at column `x`, row `y` (from the top), `None` outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 4]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = ((y * self.width + x) * 4) as usize;
        self.rgba.get(i..i + 4).map(|p| [p[0], p[1], p[2], p[3]])
    }

    /// The frame as PNG bytes (fast compression: frames are many, disk is cheap).
    pub fn encode_png(&self) -> Result<Vec<u8>> {
        encode_png(&self.rgba, self.width, self.height)
    }

    /// Writes the frame as a PNG file.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let bytes = self.encode_png()?;
        std::fs::write(path, bytes).map_err(|e| Error::write(path, e))
    }
}

/// PNG bytes of `width` × `height` packed RGBA pixels.
pub fn encode_png(rgba: &[u8], width: u32, height: u32) -> Result<Vec<u8>> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder as _;
    let mut out = Vec::with_capacity(rgba.len() / 4);
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Sub)
        .write_image(rgba, width, height, image::ExtendedColorType::Rgba8)
        .map_err(|e| {
            Error::RenderFailed(format!("PNG encoding of a {width}x{height} frame: {e}"))
        })?;
    Ok(out)
}

/// Parses `--size WxH` (each side 1..=8192 pixels).
pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let bad = || {
        Error::invalid(
            "--size",
            format!("'{s}' is not WIDTHxHEIGHT in pixels, e.g. 1280x720"),
        )
    };
    let (w, h) = s.trim().split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    gpu::check_size(w, h, 8192)?;
    Ok((w, h))
}

/// The three pipelines of a frame.
struct Pipelines {
    opaque: wgpu::RenderPipeline,
    overlay: wgpu::RenderPipeline,
    translucent: wgpu::RenderPipeline,
}

/// How one pipeline differs from the others.
struct PipelineKind<'a> {
    label: &'a str,
    module: &'a wgpu::ShaderModule,
    vertex: wgpu::VertexBufferLayout<'a>,
    cull: Option<wgpu::Face>,
    depth_write: bool,
    blend: bool,
}

fn pipeline(gpu: &Gpu, layout: &wgpu::PipelineLayout, k: PipelineKind) -> wgpu::RenderPipeline {
    gpu.device
        .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(k.label),
            layout: Some(layout),
            vertex: wgpu::VertexState {
                module: k.module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(k.vertex)],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: k.cull,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: gpu::DEPTH_FORMAT,
                depth_write_enabled: Some(k.depth_write),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: wgpu::MultisampleState {
                count: gpu.samples,
                ..Default::default()
            },
            fragment: Some(wgpu::FragmentState {
                module: k.module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: gpu::COLOR_FORMAT,
                    blend: k.blend.then_some(wgpu::BlendState::ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        })
}

/// An off-screen renderer of a fixed image size.
pub struct Renderer {
    gpu: Gpu,
    target: gpu::Target,
    pipelines: Pipelines,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    chain: Chain,
}

impl Renderer {
    /// Opens a device (see [`Gpu::new`]) and builds targets of `width` × `height` pixels.
    pub fn new(width: u32, height: u32) -> Result<Renderer> {
        gpu::check_size(width, height, 8192)?;
        Self::with_gpu(Gpu::new()?, width, height)
    }

    /// A renderer on an open device.
    pub fn with_gpu(gpu: Gpu, width: u32, height: u32) -> Result<Renderer> {
        let target = gpu::Target::new(&gpu, width, height)?;
        let shader = |label, src: &str| {
            gpu.device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(label),
                    source: wgpu::ShaderSource::Wgsl(src.into()),
                })
        };
        // Both shaders read the same uniforms: one declaration, prepended (WGSL has no include).
        let lit = shader(
            "lit",
            concat!(
                include_str!("../../shaders/globals.wgsl"),
                include_str!("../../shaders/lit.wgsl")
            ),
        );
        let overlay = shader(
            "overlay",
            concat!(
                include_str!("../../shaders/globals.wgsl"),
                include_str!("../../shaders/overlay.wgsl")
            ),
        );
        let bgl = gpu
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("globals"),
                entries: &[wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                }],
            });
        let layout = gpu
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("twin"),
                bind_group_layouts: &[Some(&bgl)],
                immediate_size: 0,
            });
        let lit_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<LitVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4],
        };
        let overlay_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<OverlayVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4, 3 => Float32x4],
        };
        let pipelines = Pipelines {
            opaque: pipeline(
                &gpu,
                &layout,
                PipelineKind {
                    label: "opaque",
                    module: &lit,
                    vertex: lit_layout.clone(),
                    cull: Some(wgpu::Face::Back),
                    depth_write: true,
                    blend: false,
                },
            ),
            overlay: pipeline(
                &gpu,
                &layout,
                PipelineKind {
                    label: "overlay",
                    module: &overlay,
                    vertex: overlay_layout,
                    cull: None,
                    depth_write: true,
                    blend: true,
                },
            ),
            translucent: pipeline(
                &gpu,
                &layout,
                PipelineKind {
                    label: "translucent",
                    module: &lit,
                    vertex: lit_layout,
                    // Convex polytopes: their front faces alone tint what lies inside or behind
                    // once, as a single glass surface.
                    cull: Some(wgpu::Face::Back),
                    depth_write: false,
                    blend: true,
                },
            ),
        };
        let globals = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        gpu.check()?;
        Ok(Renderer {
            gpu,
            target,
            pipelines,
            globals,
            bind_group,
            chain: Chain::mycobot280(),
        })
    }

    /// Image size [px].
    pub fn size(&self) -> (u32, u32) {
        (self.target.width, self.target.height)
    }

    /// The adapter, backend and sample count, in one line.
    pub fn describe(&self) -> String {
        self.gpu.describe()
    }

    /// The camera `spec` gives for `snap` at this renderer's size.
    pub fn camera_for(&self, snap: &Snapshot, spec: &CameraSpec) -> Camera {
        let (w, h) = self.size();
        spec.camera(&snap.bounds(&self.chain), w as f64 / h as f64)
    }

    /// Renders `snap` seen through `spec` (framed on `snap` itself).
    pub fn render_snapshot(&mut self, snap: &Snapshot, spec: &CameraSpec) -> Result<Frame> {
        let camera = self.camera_for(snap, spec);
        self.render_with(snap, &camera)
    }

    /// Renders `snap` seen through `camera`.
    pub fn render_with(&mut self, snap: &Snapshot, camera: &Camera) -> Result<Frame> {
        let draw = scene::build(snap, &self.chain, self.target.height);
        self.render(&draw, camera)
    }

    /// Renders a draw list through `camera` and reads the frame back.
    pub fn render(&mut self, draw: &DrawList, camera: &Camera) -> Result<Frame> {
        let (w, h) = self.size();
        let vp: [[f32; 4]; 4] = camera.view_proj(w, h).cast::<f32>().into();
        self.gpu.queue.write_buffer(
            &self.globals,
            0,
            bytemuck::bytes_of(&Globals {
                view_proj: vp,
                light_dir: light_direction(camera),
                viewport: [w as f32, h as f32, 0.0, 0.0],
            }),
        );
        let dev = &self.gpu.device;
        let buffer = |label, bytes: &[u8], usage| {
            (!bytes.is_empty()).then(|| {
                dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents: bytes,
                    usage,
                })
            })
        };
        let vb = wgpu::BufferUsages::VERTEX;
        let ib = wgpu::BufferUsages::INDEX;
        let upload = |m: &mesh::Mesh, pipeline| GpuMesh {
            vertices: buffer("vertices", bytemuck::cast_slice(&m.vertices), vb),
            indices: buffer("indices", bytemuck::cast_slice(&m.indices), ib),
            count: m.indices.len() as u32,
            pipeline,
        };
        let opaque = upload(&draw.opaque, &self.pipelines.opaque);
        let translucent = upload(&draw.translucent, &self.pipelines.translucent);
        let overlay = buffer("overlay", bytemuck::cast_slice(&draw.overlay.vertices), vb);
        let mut encoder = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("frame"),
        });
        {
            let (view, resolve) = self.target.color_attachment();
            let bg = scene::palette::BACKGROUND;
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("frame"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: resolve,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0] as f64,
                            g: bg[1] as f64,
                            b: bg[2] as f64,
                            a: 1.0,
                        }),
                        // Only the resolved image is read; the samples can go.
                        store: if resolve.is_some() {
                            wgpu::StoreOp::Discard
                        } else {
                            wgpu::StoreOp::Store
                        },
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.target.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.bind_group, &[]);
            // Opaque meshes, then the translucent faces (no depth writes), then the overlay:
            // lines and dots are hidden by solid bodies only, never tinted by the polytopes.
            opaque.draw(&mut pass);
            translucent.draw(&mut pass);
            if let Some(o) = &overlay {
                pass.set_pipeline(&self.pipelines.overlay);
                pass.set_vertex_buffer(0, o.slice(..));
                pass.draw(0..draw.overlay.vertices.len() as u32, 0..1);
            }
        }
        self.target.record_copy(&mut encoder);
        self.gpu.queue.submit([encoder.finish()]);
        let rgba = self.target.read(&self.gpu)?;
        Ok(Frame {
            width: w,
            height: h,
            rgba,
        })
    }
}

/// A mesh uploaded for one frame (no buffers when it is empty).
struct GpuMesh<'a> {
    vertices: Option<wgpu::Buffer>,
    indices: Option<wgpu::Buffer>,
    count: u32,
    pipeline: &'a wgpu::RenderPipeline,
}

impl GpuMesh<'_> {
    fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        if let (Some(v), Some(i)) = (&self.vertices, &self.indices) {
            pass.set_pipeline(self.pipeline);
            pass.set_vertex_buffer(0, v.slice(..));
            pass.set_index_buffer(i.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..self.count, 0, 0..1);
        }
    }
}

/// The key light: from behind the viewer, a little up and to the left (surfaces facing the
/// camera are bright in every view, top included).
fn light_direction(camera: &Camera) -> [f32; 4] {
    let forward = (camera.target - camera.eye).normalize();
    let right = forward.cross(&camera.up).normalize();
    let up = right.cross(&forward);
    let l = (-forward * 0.8 + up * 0.5 - right * 0.3).normalize();
    [l.x as f32, l.y as f32, l.z as f32, 0.0]
}

/// A fixed scene for timing one frame: the cluttered scenario a few dozen steps into its run
/// (scan, polytope, planned segment, path), and the renderer to draw it.
pub struct FrameBench {
    /// The renderer, at the bench's image size.
    pub renderer: Renderer,
    /// The state drawn: `cluttered` after 40 control steps.
    pub snapshot: Snapshot,
    /// The view: the default isometric preset.
    pub camera: CameraSpec,
}

impl FrameBench {
    /// Runs `cluttered` for 40 control steps and keeps the last step's snapshot.
    pub fn new(width: u32, height: u32) -> Result<FrameBench> {
        Self::with_map(width, height, false)
    }

    /// [`FrameBench::new`], with `map`: the world model on and its cells drawn (`--frame-map`).
    pub fn with_map(width: u32, height: u32, map: bool) -> Result<FrameBench> {
        let renderer = Renderer::new(width, height)?;
        let snapshot = frames::snapshot_of_run_with("cluttered", 40, map)?;
        Ok(FrameBench {
            renderer,
            snapshot,
            camera: CameraSpec::default(),
        })
    }

    /// One frame: scene build, render, read-back and PNG encoding. Returns the PNG bytes.
    pub fn frame(&mut self) -> Result<Vec<u8>> {
        self.renderer
            .render_snapshot(&self.snapshot, &self.camera)?
            .encode_png()
    }
}

/// Median wall time of one 1280×720 frame (render + read-back + PNG) over `n` frames after a
/// warm-up frame [ms]: the `frame 1280x720` figure of `twin bench`.
pub fn bench_frame(n: usize) -> Result<f64> {
    let mut b = FrameBench::new(DEFAULT_SIZE.0, DEFAULT_SIZE.1)?;
    b.frame()?;
    let mut times: Vec<f64> = (0..n.max(1))
        .map(|_| {
            let t0 = Instant::now();
            b.frame().map(|_| t0.elapsed().as_secs_f64() * 1e3)
        })
        .collect::<Result<_>>()?;
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}
