//! The GPU side of the off-screen renderer: instance, adapter and device (with an error handler
//! that turns wgpu validation errors into [`Error::Render`] or [`Error::RenderFailed`] instead of
//! panics), the render
//! targets (multisampled colour, resolve texture, depth) and the read-back of a finished frame
//! into tightly packed RGBA rows.

use std::sync::{Arc, Mutex};

use crate::{Error, Result};

/// Colour format of every target: values are stored as the shaders write them (no sRGB curve),
/// so the palette's numbers are the image's numbers.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Depth format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Samples per pixel when the adapter supports it.
pub const MSAA_SAMPLES: u32 = 4;

/// The packages that give a machine without a GPU a software adapter (Mesa), for messages.
pub const INSTALL_HINT: &str = "install Mesa's software drivers: apt-get install mesa-vulkan-drivers (or libegl1 libegl-mesa0 libgl1-mesa-dri)";

/// Environment variable that turns multisampling off (`TWIN_MSAA=1`; the default is 4).
pub const MSAA_ENV: &str = "TWIN_MSAA";

/// Samples per pixel asked for by [`MSAA_ENV`] (1 or 4; unset: 4).
fn msaa_from_env() -> Result<u32> {
    match std::env::var(MSAA_ENV) {
        Err(_) => Ok(MSAA_SAMPLES),
        Ok(v) => match v.trim() {
            "1" => Ok(1),
            "4" => Ok(MSAA_SAMPLES),
            other => Err(Error::invalid(MSAA_ENV, format!("'{other}' is not 1 or 4"))),
        },
    }
}

/// A device and queue, with what the adapter is and the first uncaptured wgpu error.
pub struct Gpu {
    /// The wgpu device every buffer, texture and pipeline is created on.
    pub device: wgpu::Device,
    /// Its queue, to which frames are submitted.
    pub queue: wgpu::Queue,
    /// What the adapter is (name, backend, device type), for messages.
    pub info: wgpu::AdapterInfo,
    /// Samples per pixel of the targets: [`MSAA_SAMPLES`], or 1 where unsupported.
    pub samples: u32,
    /// Largest texture side the device accepts [px].
    pub max_side: u32,
    errors: Arc<Mutex<Option<String>>>,
}

impl Gpu {
    /// Creates the instance, picks an adapter (no window, no surface) and opens a device.
    /// Without any adapter the error names the packages to install.
    pub fn new() -> Result<Gpu> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<Gpu> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions::default())
            .await
            .map_err(|e| Error::Render(format!("no graphics adapter ({e}); {INSTALL_HINT}")))?;
        let info = adapter.get_info();
        let supports = |f: wgpu::TextureFormat| {
            adapter
                .get_texture_format_features(f)
                .flags
                .sample_count_supported(MSAA_SAMPLES)
        };
        let wanted = msaa_from_env()?;
        let samples = if wanted > 1 && supports(COLOR_FORMAT) && supports(DEPTH_FORMAT) {
            MSAA_SAMPLES
        } else {
            1
        };
        let limits = adapter.limits();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("twin render"),
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| {
                Error::Render(format!(
                    "cannot open a device on adapter '{}' ({:?}): {e}",
                    info.name, info.backend
                ))
            })?;
        let errors = Arc::new(Mutex::new(None));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut slot) = sink.lock() {
                slot.get_or_insert_with(|| e.to_string());
            }
        }));
        Ok(Gpu {
            device,
            queue,
            info,
            samples,
            max_side: limits.max_texture_dimension_2d,
            errors,
        })
    }

    /// One line about the adapter: name, backend, device type, samples.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?}), {}x MSAA",
            self.info.name, self.info.backend, self.info.device_type, self.samples
        )
    }

    /// The first wgpu error reported since the last call, as an [`Error::Render`] (the
    /// renderer cannot start).
    pub fn check(&self) -> Result<()> {
        self.check_as(Error::Render)
    }

    /// The first wgpu error reported since the last call, as `make` makes it
    /// ([`Error::RenderFailed`] once frames are being drawn).
    pub fn check_as(&self, make: fn(String) -> Error) -> Result<()> {
        let taken = self.errors.lock().ok().and_then(|mut e| e.take());
        match taken {
            Some(e) => Err(make(format!("wgpu error: {e}"))),
            None => Ok(()),
        }
    }
}

/// Bytes per row of a texture → buffer copy of `width` RGBA8 pixels: padded to wgpu's
/// 256-byte alignment.
pub fn padded_row_bytes(width: u32) -> u32 {
    let unpadded = width * 4;
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    unpadded.div_ceil(align) * align
}

/// Copies the `height` rows of `width` RGBA pixels out of a buffer whose rows are `padded`
/// bytes apart.
pub fn unpad_rows(data: &[u8], width: u32, height: u32, padded: u32) -> Vec<u8> {
    let row = (width * 4) as usize;
    let mut out = Vec::with_capacity(row * height as usize);
    for r in 0..height as usize {
        let start = r * padded as usize;
        out.extend_from_slice(&data[start..start + row]);
    }
    out
}

/// The textures a frame is drawn into and the buffer it is read back through.
pub struct Target {
    /// Image width [px].
    pub width: u32,
    /// Image height [px].
    pub height: u32,
    /// Multisampled colour (drawn into), `None` at 1 sample.
    pub msaa: Option<wgpu::TextureView>,
    /// Single-sample colour: the resolve target, copied to `readback`.
    pub color: wgpu::Texture,
    /// View of `color`.
    pub color_view: wgpu::TextureView,
    /// Depth buffer ([`DEPTH_FORMAT`], the targets' sample count), cleared every frame.
    pub depth: wgpu::TextureView,
    /// Buffer the resolved colour is copied into and mapped from, rows padded to `padded_row`.
    pub readback: wgpu::Buffer,
    /// Bytes per row in `readback`: 4 × `width` rounded up to wgpu's row alignment (256).
    pub padded_row: u32,
}

/// Checks an image size against the device: both sides at least 1 and at most `max_side`.
pub fn check_size(width: u32, height: u32, max_side: u32) -> Result<()> {
    if width == 0 || height == 0 || width > max_side || height > max_side {
        return Err(Error::invalid(
            "--size",
            format!("{width}x{height}: each side must be in 1..={max_side} pixels"),
        ));
    }
    Ok(())
}

impl Target {
    /// Targets of `width` × `height` pixels with the device's sample count.
    pub fn new(gpu: &Gpu, width: u32, height: u32) -> Result<Target> {
        check_size(width, height, gpu.max_side)?;
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let texture = |label, format, samples, usage| {
            gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let view = |t: &wgpu::Texture| t.create_view(&wgpu::TextureViewDescriptor::default());
        let attach = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let color = texture(
            "colour",
            COLOR_FORMAT,
            1,
            attach | wgpu::TextureUsages::COPY_SRC,
        );
        let msaa = (gpu.samples > 1)
            .then(|| view(&texture("colour msaa", COLOR_FORMAT, gpu.samples, attach)));
        let depth = view(&texture("depth", DEPTH_FORMAT, gpu.samples, attach));
        let padded_row = padded_row_bytes(width);
        let readback = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded_row as u64 * height as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        gpu.check()?;
        Ok(Target {
            width,
            height,
            msaa,
            color_view: view(&color),
            color,
            depth,
            readback,
            padded_row,
        })
    }

    /// The view to draw into and the one to resolve into (none at 1 sample).
    pub fn color_attachment(&self) -> (&wgpu::TextureView, Option<&wgpu::TextureView>) {
        match &self.msaa {
            Some(m) => (m, Some(&self.color_view)),
            None => (&self.color_view, None),
        }
    }

    /// Records the copy of the resolved colour into the read-back buffer.
    pub fn record_copy(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.color,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d {
                width: self.width,
                height: self.height,
                depth_or_array_layers: 1,
            },
        );
    }

    /// Waits for the submitted copy and returns the frame as packed RGBA rows (top row first).
    pub fn read(&self, gpu: &Gpu) -> Result<Vec<u8>> {
        let slice = self.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        gpu.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::RenderFailed(format!("waiting for the frame: {e}")))?;
        rx.recv()
            .map_err(|_| Error::RenderFailed("the read-back was dropped".into()))?
            .map_err(|e| Error::RenderFailed(format!("mapping the read-back buffer: {e}")))?;
        let pixels = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| Error::RenderFailed(format!("reading the frame: {e}")))?;
            unpad_rows(&view, self.width, self.height, self.padded_row)
        };
        self.readback.unmap();
        gpu.check_as(Error::RenderFailed)?;
        Ok(pixels)
    }
}
