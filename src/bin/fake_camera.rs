//! `coilpick-fake-camera`: a GigE Vision camera that serves image files, for trying the
//! cameras without hardware and for the GenICam tests. It is libaravis' fake camera (the one
//! `arv-fake-gv-camera-0.8` runs) with the images as its fill pattern: each frame is the next
//! file's pixels in turn (Mono8, or the same values in the top bits of Mono10/12/16), whatever
//! the exposure and gain. It runs until stdin closes or it is killed.

use anyhow::{Context, Result, bail};
use clap::Parser;
use std::io::{Read, Write};

/// Serve an image file as a GigE Vision camera.
#[derive(Parser)]
#[command(name = "coilpick-fake-camera", version)]
struct Args {
    /// The address to serve on (GVCP port 3956), one per camera: 127.0.0.1, 127.0.0.2, ...
    #[arg(long, default_value = "127.0.0.1")]
    address: String,
    /// The camera's serial number.
    #[arg(long)]
    serial: String,
    /// The images it sends, one per frame in turn (any format coilpick reads; converted to
    /// gray; all of one size).
    #[arg(long, num_args = 1.., required = true)]
    image: Vec<std::path::PathBuf>,
}

mod fill {
    //! The fill pattern: the one place this program reaches into libaravis directly, because
    //! the safe bindings have no way to set a fake camera's fill callback.
    #![allow(unsafe_code)]

    use aravis::glib::translate::ToGlibPtr;

    /// The image the callback copies into every frame; leaked, as it lives as long as the
    /// camera, which is the whole process.
    pub struct Pattern {
        /// Width, px.
        pub width: usize,
        /// Height, px.
        pub height: usize,
        /// Row-major 8-bit gray pixels of each frame, sent in turn.
        pub frames: Vec<Vec<u8>>,
    }

    /// What the callback is given: the image and the camera it fills frames for.
    struct Fill {
        pattern: Pattern,
        camera: *mut aravis_sys::ArvFakeCamera,
        /// How many frames have been filled.
        filled: std::sync::atomic::AtomicUsize,
    }

    /// Makes `camera` send `pattern` in every frame.
    pub fn install(camera: &aravis::FakeCamera, pattern: Pattern) {
        let ptr: *mut aravis_sys::ArvFakeCamera = camera.to_glib_none().0;
        let data: &'static Fill = Box::leak(Box::new(Fill {
            pattern,
            camera: ptr,
            filled: std::sync::atomic::AtomicUsize::new(0),
        }));
        // SAFETY: `ptr` is a live fake camera (the caller keeps it for the whole process), the
        // callback has the signature libaravis calls, and `data` is never freed.
        unsafe {
            aravis_sys::arv_fake_camera_set_fill_pattern(
                ptr,
                Some(fill_callback),
                std::ptr::from_ref(data).cast_mut().cast(),
            );
        }
    }

    /// Called by libaravis for every frame, with the frame's buffer sized for the camera's
    /// current width, height and pixel format.
    unsafe extern "C" fn fill_callback(
        buffer: *mut aravis_sys::ArvBuffer,
        data: *mut std::ffi::c_void,
        _exposure_us: u32,
        _gain: u32,
        pixel_format: aravis_sys::ArvPixelFormat,
    ) {
        if buffer.is_null() || data.is_null() {
            return;
        }
        // SAFETY: `data` is the `Fill` leaked by `install`; `buffer` is the frame libaravis is
        // filling. libaravis calls this only after checking that the buffer holds at least
        // the camera's payload (`arv_fake_camera_get_payload`: width x height x bytes per
        // pixel), so the slice is that long. (`arv_buffer_get_data` reports the received size,
        // still 0 at this point, not the allocated one.)
        let ((pattern, pixels), width, height, x0, y0, out) = unsafe {
            let fill = &*data.cast::<Fill>();
            let width = aravis_sys::arv_buffer_get_image_width(buffer);
            let height = aravis_sys::arv_buffer_get_image_height(buffer);
            let x0 = aravis_sys::arv_buffer_get_image_x(buffer);
            let y0 = aravis_sys::arv_buffer_get_image_y(buffer);
            let payload = aravis_sys::arv_fake_camera_get_payload(fill.camera);
            let ptr = aravis_sys::arv_buffer_get_data(buffer, std::ptr::null_mut()).cast::<u8>();
            if ptr.is_null() {
                return;
            }
            let len = payload;
            let k = fill
                .filled
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let frames = &fill.pattern.frames;
            let Some(pixels) = frames.get(k % frames.len().max(1)) else {
                return;
            };
            (
                (&fill.pattern, pixels),
                width,
                height,
                x0,
                y0,
                std::slice::from_raw_parts_mut(ptr, len),
            )
        };
        let as_usize = |v: i32| usize::try_from(v).unwrap_or(0);
        let region = [
            as_usize(x0),
            as_usize(y0),
            as_usize(width),
            as_usize(height),
        ];
        copy_into(out, pattern, pixels, region, pixel_format);
    }

    /// Copies the region `[x, y, width, height]` of `pixels` (the pattern's size) into a
    /// frame of `pixel_format`: Mono8 as it is, 16-bit formats with the value in the top bits
    /// and the low bits a copy of its top bits (so 255 stays full scale). Outside the pattern
    /// the frame is black; nothing is written past `out`.
    fn copy_into(
        out: &mut [u8],
        pattern: &Pattern,
        pixels: &[u8],
        region: [usize; 4],
        pixel_format: aravis_sys::ArvPixelFormat,
    ) {
        let [x0, y0, width, height] = region;
        let bits = (pixel_format >> 16) & 0xff;
        let shift = match pixel_format {
            aravis_sys::ARV_PIXEL_FORMAT_MONO_10 => 2,
            aravis_sys::ARV_PIXEL_FORMAT_MONO_12 => 4,
            aravis_sys::ARV_PIXEL_FORMAT_MONO_16 => 8,
            _ => 0,
        };
        let bytes = if bits == 16 { 2 } else { 1 };
        for y in 0..height {
            for x in 0..width {
                let (sx, sy) = (x + x0, y + y0);
                let v = if sx < pattern.width && sy < pattern.height {
                    pixels[sy * pattern.width + sx]
                } else {
                    0
                };
                let i = (y * width + x) * bytes;
                if i + bytes > out.len() {
                    return;
                }
                if bytes == 1 {
                    out[i] = v;
                } else {
                    // The value in the top bits, the low bits a copy of its top bits (so 255
                    // stays full scale).
                    let wide = (u16::from(v) << shift) | (u16::from(v) >> (8 - shift.min(8)));
                    out[i..i + 2].copy_from_slice(&wide.to_le_bytes());
                }
            }
        }
    }
}

/// The images' pixels, all of one size within the fake camera's 2048 x 2048 sensor.
fn load_frames(paths: &[std::path::PathBuf]) -> Result<(u32, u32, Vec<Vec<u8>>)> {
    let mut size = None;
    let mut frames = Vec::with_capacity(paths.len());
    for path in paths {
        let image = coilpick::camera::load_gray(path)?.image;
        let (w, h) = image.dimensions();
        if w > 2048 || h > 2048 {
            bail!(
                "{}: {w}x{h} px, the fake camera's sensor is at most 2048x2048",
                path.display()
            );
        }
        if let Some((w0, h0)) = size
            && (w0, h0) != (w, h)
        {
            bail!(
                "{}: {w}x{h} px, the first image is {w0}x{h0}: a camera has one size",
                path.display()
            );
        }
        size = Some((w, h));
        frames.push(image.into_raw());
    }
    let (w, h) = size.context("no image given")?;
    Ok((w, h, frames))
}

fn main() -> Result<()> {
    let args = Args::parse();
    let (w, h, frames) = load_frames(&args.image)?;
    let gv = aravis::GvFakeCamera::new(Some(&args.address), Some(&args.serial));
    if !gv.is_running() {
        bail!(
            "cannot serve on {} (is the address on an interface of this machine, and port 3956 free?)",
            args.address
        );
    }
    let camera = gv.fake_camera().context("the fake camera")?;
    let reg = |r: i32| u32::try_from(r).unwrap_or(0);
    for (r, v) in [
        (aravis_sys::ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH, w),
        (aravis_sys::ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT, h),
        (aravis_sys::ARV_FAKE_CAMERA_REGISTER_WIDTH, w),
        (aravis_sys::ARV_FAKE_CAMERA_REGISTER_HEIGHT, h),
    ] {
        camera.write_register(reg(r), v);
    }
    // The software trigger is looked at this often; 200 Hz keeps its latency to 5 ms.
    camera.set_trigger_frequency(200.0);
    fill::install(
        &camera,
        fill::Pattern {
            width: w as usize,
            height: h as usize,
            frames,
        },
    );
    // The line a test or a script waits for before it opens the camera.
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "coilpick-fake-camera: serving {} ({w}x{h}, {} images in turn) as serial {} on {}",
        args.image[0].display(),
        args.image.len(),
        args.serial,
        args.address
    )?;
    out.flush()?;
    drop(out);
    let mut sink = Vec::new();
    let _ = std::io::stdin().read_to_end(&mut sink);
    drop(gv);
    Ok(())
}
