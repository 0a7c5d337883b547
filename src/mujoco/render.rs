//! Headless offscreen rendering through OSMesa (Mesa's llvmpipe): MuJoCo's `mjr_*`
//! renderer into an RGB buffer, for PNG frames of episodes.

use super::bindings as ffi;
use super::{Data, MjError, MjResult, Model};
use std::os::raw::{c_int, c_uint, c_void};
use std::sync::Arc;

#[allow(non_camel_case_types)]
type OSMesaContext = *mut c_void;
const OSMESA_RGBA: c_uint = 0x1908;
const GL_UNSIGNED_BYTE: c_uint = 0x1401;

unsafe extern "C" {
    fn OSMesaCreateContextExt(
        format: c_uint,
        depth: c_int,
        stencil: c_int,
        accum: c_int,
        share: OSMesaContext,
    ) -> OSMesaContext;
    fn OSMesaMakeCurrent(
        ctx: OSMesaContext,
        buffer: *mut c_void,
        ty: c_uint,
        width: c_int,
        height: c_int,
    ) -> u8;
    fn OSMesaDestroyContext(ctx: OSMesaContext);
}

/// Camera placement of a free camera.
#[derive(Debug, Clone, Copy)]
pub struct CameraView {
    /// Point looked at (world).
    pub lookat: [f64; 3],
    /// Distance from it (m).
    pub distance: f64,
    /// Azimuth (deg).
    pub azimuth: f64,
    /// Elevation (deg, negative = from above).
    pub elevation: f64,
}

/// An offscreen renderer bound to one model (not `Send`: the GL context is per thread).
pub struct Renderer {
    ctx: OSMesaContext,
    _buf: Vec<u8>,
    scn: Box<ffi::mjvScene>,
    con: Box<ffi::mjrContext>,
    cam: ffi::mjvCamera,
    opt: ffi::mjvOption,
    model: Arc<Model>,
    /// Frame width (px).
    pub width: usize,
    /// Frame height (px).
    pub height: usize,
}

impl Renderer {
    /// Creates an OSMesa context and MuJoCo render context of `width`×`height`
    /// (at most the model's offscreen buffer size).
    pub fn new(model: &Arc<Model>, width: usize, height: usize) -> MjResult<Renderer> {
        let (bw, bh) = (1280usize, 960usize);
        if width > bw || height > bh {
            return Err(MjError::Runtime(format!(
                "frame {width}x{height} exceeds the offscreen buffer {bw}x{bh}"
            )));
        }
        unsafe {
            let ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, std::ptr::null_mut());
            if ctx.is_null() {
                return Err(MjError::Runtime("OSMesaCreateContextExt failed".into()));
            }
            let mut buf = vec![0u8; bw * bh * 4];
            if OSMesaMakeCurrent(
                ctx,
                buf.as_mut_ptr() as *mut c_void,
                GL_UNSIGNED_BYTE,
                bw as c_int,
                bh as c_int,
            ) == 0
            {
                OSMesaDestroyContext(ctx);
                return Err(MjError::Runtime("OSMesaMakeCurrent failed".into()));
            }
            let mut scn: Box<ffi::mjvScene> = Box::new_zeroed().assume_init();
            let mut con: Box<ffi::mjrContext> = Box::new_zeroed().assume_init();
            let mut cam: ffi::mjvCamera = std::mem::zeroed();
            let mut opt: ffi::mjvOption = std::mem::zeroed();
            ffi::mjv_defaultScene(&mut *scn);
            ffi::mjv_defaultCamera(&mut cam);
            ffi::mjv_defaultOption(&mut opt);
            ffi::mjr_defaultContext(&mut *con);
            ffi::mjv_makeScene(model.ptr, &mut *scn, 2000);
            ffi::mjr_makeContext(model.ptr, &mut *con, ffi::mjFONTSCALE_150 as c_int);
            ffi::mjr_setBuffer(ffi::mjFB_OFFSCREEN as c_int, &mut *con);
            if let Some(e) = super::take_error() {
                return Err(MjError::Runtime(format!("render context: {e}")));
            }
            cam.type_ = ffi::mjCAMERA_FREE as c_int;
            Ok(Renderer {
                ctx,
                _buf: buf,
                scn,
                con,
                cam,
                opt,
                model: model.clone(),
                width,
                height,
            })
        }
    }

    /// Sets the free camera.
    pub fn set_camera(&mut self, v: CameraView) {
        self.cam.lookat = v.lookat;
        self.cam.distance = v.distance;
        self.cam.azimuth = v.azimuth;
        self.cam.elevation = v.elevation;
    }

    /// Renders `data` into `rgb` (width × height × 3, top row first).
    pub fn render(&mut self, data: &mut Data, rgb: &mut Vec<u8>) {
        let (w, h) = (self.width, self.height);
        rgb.resize(w * h * 3, 0);
        let mut tmp = vec![0u8; w * h * 3];
        unsafe {
            OSMesaMakeCurrent(
                self.ctx,
                self._buf.as_mut_ptr() as *mut c_void,
                GL_UNSIGNED_BYTE,
                1280,
                960,
            );
            ffi::mjv_updateScene(
                self.model.ptr,
                data.raw_mut(),
                &self.opt,
                std::ptr::null(),
                &mut self.cam,
                ffi::mjCAT_ALL as c_int,
                &mut *self.scn,
            );
            let vp = ffi::mjrRect {
                left: 0,
                bottom: 0,
                width: w as c_int,
                height: h as c_int,
            };
            ffi::mjr_render(vp, &mut *self.scn, &*self.con);
            ffi::mjr_readPixels(tmp.as_mut_ptr(), std::ptr::null_mut(), vp, &*self.con);
        }
        for r in 0..h {
            let src = &tmp[(h - 1 - r) * w * 3..(h - r) * w * 3];
            rgb[r * w * 3..(r + 1) * w * 3].copy_from_slice(src);
        }
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        unsafe {
            ffi::mjr_freeContext(&mut *self.con);
            ffi::mjv_freeScene(&mut *self.scn);
            OSMesaDestroyContext(self.ctx);
        }
    }
}
