//! Safe wrappers over Debian's MuJoCo 2.2.2 C library: with `crate::os`, the only code with
//! `unsafe`.
//!
//! * [`Model`] owns an `mjModel*`; it is immutable after load and shared read-only across
//!   threads (`Send + Sync`), usually as `Arc<Model>`.
//! * [`Data`] owns an `mjData*` for one thread (`Send`, not `Sync`) and keeps its model alive.
//! * An error/warning handler is installed once per process so MuJoCo never calls `exit()`;
//!   errors raised inside a call are recorded and surfaced by the wrapper that made the call.
//!   No Rust panic ever unwinds through C: the handlers only copy the message.

#[allow(
    non_upper_case_globals,
    non_camel_case_types,
    non_snake_case,
    dead_code,
    clippy::all,
    missing_docs,
    unsafe_op_in_unsafe_fn,
    unused_imports
)]
mod bindings;

pub mod render;

use std::cell::RefCell;
use std::ffi::{CStr, CString};
use std::os::raw::{c_char, c_int};
use std::sync::{Arc, Once};

use bindings as ffi;

/// Errors raised by MuJoCo or by these wrappers.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MjError {
    /// The model XML could not be compiled; carries MuJoCo's own message.
    #[error("MuJoCo could not load the model: {0}")]
    Load(String),
    /// `mju_error` was raised during a call.
    #[error("MuJoCo error: {0}")]
    Runtime(String),
    /// A named object was not found in the model.
    #[error("no {kind} named `{name}` in the model")]
    NotFound {
        /// Object kind (body, geom, site, joint, actuator).
        kind: &'static str,
        /// The name looked up.
        name: String,
    },
    /// The simulation state became non-finite or a MuJoCo warning fired.
    #[error("simulation diverged: {0}")]
    Diverged(String),
}

/// Result alias for this module.
pub type MjResult<T> = Result<T, MjError>;

thread_local! {
    static LAST_ERROR: RefCell<Option<String>> = const { RefCell::new(None) };
}
static INIT: Once = Once::new();

/// Copies a C message into an owned string (never panics: called from inside C).
unsafe fn c_message(msg: *const c_char) -> String {
    if msg.is_null() {
        String::from("(null)")
    } else {
        unsafe { CStr::from_ptr(msg) }
            .to_string_lossy()
            .into_owned()
    }
}

unsafe extern "C" fn on_error(msg: *const c_char) {
    let s = unsafe { c_message(msg) };
    let _ = LAST_ERROR.try_with(|e| {
        if let Ok(mut e) = e.try_borrow_mut() {
            *e = Some(s);
        }
    });
}

unsafe extern "C" fn on_warning(msg: *const c_char) {
    // Instead of MuJoCo's default (printing, and MUJOCO_LOG.TXT in the working directory):
    // visible at -v. Per-step warnings of a rollout are also read from `d->warning`.
    let s = unsafe { c_message(msg) };
    tracing::debug!("MuJoCo warning: {s}");
}

/// Installs the process-wide error and warning handlers (idempotent).
pub fn init() {
    INIT.call_once(|| unsafe {
        ffi::mju_user_error = Some(on_error);
        ffi::mju_user_warning = Some(on_warning);
    });
}

fn take_error() -> Option<String> {
    LAST_ERROR.with(|e| e.borrow_mut().take())
}

/// MuJoCo's version string, e.g. `"2.2.2"`.
pub fn version() -> String {
    unsafe { CStr::from_ptr(ffi::mj_versionString()) }
        .to_string_lossy()
        .into_owned()
}

/// Object kinds used for name lookups.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjKind {
    /// A body.
    Body,
    /// A joint.
    Joint,
    /// A geom.
    Geom,
    /// A site.
    Site,
    /// An actuator.
    Actuator,
}

impl ObjKind {
    fn raw(self) -> c_int {
        (match self {
            ObjKind::Body => ffi::mjOBJ_BODY,
            ObjKind::Joint => ffi::mjOBJ_JOINT,
            ObjKind::Geom => ffi::mjOBJ_GEOM,
            ObjKind::Site => ffi::mjOBJ_SITE,
            ObjKind::Actuator => ffi::mjOBJ_ACTUATOR,
        }) as c_int
    }
    fn label(self) -> &'static str {
        match self {
            ObjKind::Body => "body",
            ObjKind::Joint => "joint",
            ObjKind::Geom => "geom",
            ObjKind::Site => "site",
            ObjKind::Actuator => "actuator",
        }
    }
}

/// A compiled MuJoCo model, read-only after load.
pub struct Model {
    ptr: *mut ffi::mjModel,
}

// SAFETY: after loading, the model is never mutated through this wrapper; MuJoCo's
// simulation functions take `const mjModel*`, so concurrent readers are sound.
unsafe impl Send for Model {}
unsafe impl Sync for Model {}

impl Drop for Model {
    fn drop(&mut self) {
        unsafe { ffi::mj_deleteModel(self.ptr) }
    }
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Model(nq={}, nv={}, nu={}, nbody={}, ngeom={})",
            self.nq(),
            self.nv(),
            self.nu(),
            self.nbody(),
            self.ngeom()
        )
    }
}

macro_rules! model_count {
    ($($name:ident),*) => {$(
        #[doc = concat!("`m->", stringify!($name), "`.")]
        pub fn $name(&self) -> usize { unsafe { (*self.ptr).$name as usize } }
    )*};
}

impl Model {
    /// Compiles a model from an MJCF string (via MuJoCo's virtual file system).
    pub fn from_xml_str(xml: &str) -> MjResult<Arc<Model>> {
        init();
        let name = CString::new("singulate_scene.xml").expect("static name");
        let bytes = xml.as_bytes();
        let len = c_int::try_from(bytes.len())
            .map_err(|_| MjError::Load("model XML larger than 2 GiB".into()))?;
        unsafe {
            let mut vfs: Box<ffi::mjVFS> = Box::new_zeroed().assume_init();
            ffi::mj_defaultVFS(&mut *vfs);
            if ffi::mj_makeEmptyFileVFS(&mut *vfs, name.as_ptr(), len) != 0 {
                return Err(MjError::Load("could not allocate the virtual file".into()));
            }
            let idx = ffi::mj_findFileVFS(&*vfs, name.as_ptr());
            if idx < 0 {
                ffi::mj_deleteVFS(&mut *vfs);
                return Err(MjError::Load("virtual file vanished".into()));
            }
            let dst = vfs.filedata[idx as usize] as *mut u8;
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), dst, bytes.len());
            let r = Self::load(name.as_ptr(), &*vfs);
            ffi::mj_deleteVFS(&mut *vfs);
            r
        }
    }

    /// Compiles a model from an MJCF file on disk.
    pub fn from_xml_file(path: &std::path::Path) -> MjResult<Arc<Model>> {
        init();
        let p = CString::new(path.to_string_lossy().as_bytes())
            .map_err(|_| MjError::Load(format!("path {} contains NUL", path.display())))?;
        unsafe { Self::load(p.as_ptr(), std::ptr::null()) }
    }

    unsafe fn load(name: *const c_char, vfs: *const ffi::mjVFS) -> MjResult<Arc<Model>> {
        let mut err = [0 as c_char; 1000];
        let _ = take_error();
        let ptr = unsafe { ffi::mj_loadXML(name, vfs, err.as_mut_ptr(), err.len() as c_int) };
        if ptr.is_null() {
            let msg = unsafe { CStr::from_ptr(err.as_ptr()) }
                .to_string_lossy()
                .into_owned();
            let msg = if msg.is_empty() {
                take_error().unwrap_or_else(|| "unknown error".into())
            } else {
                msg
            };
            return Err(MjError::Load(msg));
        }
        if let Some(e) = take_error() {
            unsafe { ffi::mj_deleteModel(ptr) };
            return Err(MjError::Load(e));
        }
        Ok(Arc::new(Model { ptr }))
    }

    model_count!(nq, nv, nu, na, nbody, ngeom, nsite, njnt, nmocap);

    /// `m->opt.timestep` in seconds.
    pub fn timestep_s(&self) -> f64 {
        unsafe { (*self.ptr).opt.timestep }
    }

    /// A copy of this model stepping every `timestep_s` instead (`mj_copyModel`, then
    /// `opt.timestep`): the same sizes, so a [`Data`] made for either steps with the other
    /// ([`Data::use_model`]). `timestep_s` must be finite and positive.
    pub fn with_timestep(&self, timestep_s: f64) -> MjResult<Arc<Model>> {
        if !(timestep_s.is_finite() && timestep_s > 0.0) {
            return Err(MjError::Runtime(format!(
                "a model's timestep must be finite and positive, not {timestep_s}"
            )));
        }
        let _ = take_error();
        let ptr = unsafe { ffi::mj_copyModel(std::ptr::null_mut(), self.ptr) };
        if ptr.is_null() {
            return Err(MjError::Runtime(
                take_error().unwrap_or_else(|| "mj_copyModel failed".into()),
            ));
        }
        unsafe { (*ptr).opt.timestep = timestep_s };
        Ok(Arc::new(Model { ptr }))
    }

    /// Whether an `mjData` made for `other` is laid out as one made for this model (every
    /// size `mj_makeData` allocates by), so that either model may step it.
    pub fn same_layout(&self, other: &Model) -> bool {
        let (a, b) = unsafe { (&*self.ptr, &*other.ptr) };
        a.nbuffer == b.nbuffer
            && a.nstack == b.nstack
            && a.nuserdata == b.nuserdata
            && a.nsensordata == b.nsensordata
            && a.nconmax == b.nconmax
            && a.njmax == b.njmax
            && (a.nq, a.nv, a.nu, a.na, a.nbody, a.nmocap)
                == (b.nq, b.nv, b.nu, b.na, b.nbody, b.nmocap)
    }

    /// The id of a named object, or `NotFound`.
    pub fn id(&self, kind: ObjKind, name: &str) -> MjResult<usize> {
        let c = CString::new(name).map_err(|_| MjError::NotFound {
            kind: kind.label(),
            name: name.into(),
        })?;
        let id = unsafe { ffi::mj_name2id(self.ptr, kind.raw(), c.as_ptr()) };
        if id < 0 {
            Err(MjError::NotFound {
                kind: kind.label(),
                name: name.into(),
            })
        } else {
            Ok(id as usize)
        }
    }

    /// The name of an object by id (empty if unnamed).
    pub fn name(&self, kind: ObjKind, id: usize) -> String {
        let p = unsafe { ffi::mj_id2name(self.ptr, kind.raw(), id as c_int) };
        if p.is_null() {
            String::new()
        } else {
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    }

    /// `m->jnt_qposadr[j]`.
    pub fn jnt_qposadr(&self, j: usize) -> usize {
        unsafe { *(*self.ptr).jnt_qposadr.add(j) as usize }
    }
    /// `m->jnt_dofadr[j]`.
    pub fn jnt_dofadr(&self, j: usize) -> usize {
        unsafe { *(*self.ptr).jnt_dofadr.add(j) as usize }
    }
    /// `m->body_jntadr[b]` (or `None` for a body without joints).
    pub fn body_jntadr(&self, b: usize) -> Option<usize> {
        let a = unsafe { *(*self.ptr).body_jntadr.add(b) };
        (a >= 0).then_some(a as usize)
    }
    /// `m->geom_bodyid[g]`.
    pub fn geom_bodyid(&self, g: usize) -> usize {
        unsafe { *(*self.ptr).geom_bodyid.add(g) as usize }
    }
    /// `m->geom_type[g]` (mjtGeom: 2 sphere, 3 capsule, 4 ellipsoid, 5 cylinder, 6 box, ...).
    pub fn geom_type(&self, g: usize) -> i32 {
        unsafe { *(*self.ptr).geom_type.add(g) }
    }
    /// `m->geom_size[3g..3g+3]`.
    pub fn geom_size(&self, g: usize) -> [f64; 3] {
        unsafe {
            let p = (*self.ptr).geom_size.add(3 * g);
            [*p, *p.add(1), *p.add(2)]
        }
    }
    /// `m->geom_rgba[4g..4g+4]`.
    pub fn geom_rgba(&self, g: usize) -> [f32; 4] {
        unsafe {
            let p = (*self.ptr).geom_rgba.add(4 * g);
            [*p, *p.add(1), *p.add(2), *p.add(3)]
        }
    }
    /// `m->geom_group[g]` (visualization group).
    pub fn geom_group(&self, g: usize) -> i32 {
        unsafe { *(*self.ptr).geom_group.add(g) }
    }
    /// `m->body_rootid[b]`.
    pub fn body_rootid(&self, b: usize) -> usize {
        unsafe { *(*self.ptr).body_rootid.add(b) as usize }
    }
    /// `m->body_mass[b]` in kg.
    pub fn body_mass(&self, b: usize) -> f64 {
        unsafe { *(*self.ptr).body_mass.add(b) }
    }
    /// `m->jnt_range[2j..2j+2]`.
    pub fn jnt_range(&self, j: usize) -> [f64; 2] {
        unsafe {
            let p = (*self.ptr).jnt_range.add(2 * j);
            [*p, *p.add(1)]
        }
    }
    /// `m->actuator_ctrlrange[2a..2a+2]`.
    pub fn actuator_ctrlrange(&self, a: usize) -> [f64; 2] {
        unsafe {
            let p = (*self.ptr).actuator_ctrlrange.add(2 * a);
            [*p, *p.add(1)]
        }
    }
    /// Initial configuration `m->qpos0`.
    pub fn qpos0(&self) -> &[f64] {
        unsafe { std::slice::from_raw_parts((*self.ptr).qpos0, self.nq()) }
    }
    /// `m->nconmax` (contact buffer size).
    pub fn nconmax(&self) -> usize {
        unsafe { (*self.ptr).nconmax as usize }
    }
}

/// One detected contact, copied out of `d->contact`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Signed distance (negative = penetration).
    pub dist: f64,
    /// Contact position (world).
    pub pos: [f64; 3],
    /// Contact normal (world), pointing from geom1 towards geom2.
    pub normal: [f64; 3],
    /// First geom.
    pub geom1: usize,
    /// Second geom.
    pub geom2: usize,
    /// True if the contact is excluded from the solver (e.g. detector contacts).
    pub excluded: bool,
    /// Index of the contact's first constraint row, or `None` when it makes no force.
    pub efc_address: Option<usize>,
}

/// Simulation state for one thread.
pub struct Data {
    ptr: *mut ffi::mjData,
    model: Arc<Model>,
}

// SAFETY: `mjData` is plain memory owned by this wrapper; moving it to another thread is
// fine, concurrent use is not (hence no `Sync`).
unsafe impl Send for Data {}

impl Drop for Data {
    fn drop(&mut self) {
        unsafe { ffi::mj_deleteData(self.ptr) }
    }
}

macro_rules! data_slice {
    ($($name:ident, $name_mut:ident, $len:expr;)*) => {$(
        #[doc = concat!("`d->", stringify!($name), "`.")]
        pub fn $name(&self) -> &[f64] {
            let n: usize = $len(&*self.model);
            unsafe { std::slice::from_raw_parts((*self.ptr).$name, n) }
        }
        #[doc = concat!("`d->", stringify!($name), "`, mutable.")]
        pub fn $name_mut(&mut self) -> &mut [f64] {
            let n: usize = $len(&*self.model);
            unsafe { std::slice::from_raw_parts_mut((*self.ptr).$name, n) }
        }
    )*};
}

impl Data {
    /// Allocates data for `model`, reset to `qpos0`.
    pub fn new(model: &Arc<Model>) -> MjResult<Data> {
        init();
        let ptr = unsafe { ffi::mj_makeData(model.ptr) };
        if ptr.is_null() {
            return Err(MjError::Runtime(
                take_error().unwrap_or_else(|| "mj_makeData failed".into()),
            ));
        }
        Ok(Data {
            ptr,
            model: Arc::clone(model),
        })
    }

    /// The model this data belongs to.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// Steps with `model` from now on: a model of the same layout (for example the same
    /// scene at another timestep, [`Model::with_timestep`]); the state is kept. An error,
    /// and the data unchanged, when the layouts differ.
    pub fn use_model(&mut self, model: &Arc<Model>) -> MjResult<()> {
        if Arc::ptr_eq(&self.model, model) {
            return Ok(());
        }
        if !self.model.same_layout(model) {
            return Err(MjError::Runtime(
                "the model's sizes differ from those this data was made for".into(),
            ));
        }
        self.model = Arc::clone(model);
        Ok(())
    }

    /// `mj_resetData`.
    pub fn reset(&mut self) {
        unsafe { ffi::mj_resetData(self.model.ptr, self.ptr) };
        self.clear_warnings();
    }

    /// One physics step (`mj_step`). Returns an error if MuJoCo raised an error, a warning
    /// (contact/constraint buffer overflow, bad qacc, ...) fired, or the state is non-finite.
    pub fn step(&mut self) -> MjResult<()> {
        unsafe { ffi::mj_step(self.model.ptr, self.ptr) };
        self.check()
    }

    /// `mj_step1` (position-dependent computations, before setting controls).
    pub fn step1(&mut self) {
        unsafe { ffi::mj_step1(self.model.ptr, self.ptr) };
    }

    /// `mj_step2` (the rest of the step, after setting controls).
    pub fn step2(&mut self) -> MjResult<()> {
        unsafe { ffi::mj_step2(self.model.ptr, self.ptr) };
        self.check()
    }

    /// `mj_forward`.
    pub fn forward(&mut self) -> MjResult<()> {
        unsafe { ffi::mj_forward(self.model.ptr, self.ptr) };
        self.check()
    }

    /// `mj_kinematics` + `mj_comPos` (positions and frames only).
    pub fn kinematics(&mut self) {
        unsafe {
            ffi::mj_kinematics(self.model.ptr, self.ptr);
            ffi::mj_comPos(self.model.ptr, self.ptr);
        }
    }

    fn check(&mut self) -> MjResult<()> {
        if let Some(e) = take_error() {
            return Err(MjError::Runtime(e));
        }
        let d = unsafe { &mut *self.ptr };
        for (i, w) in d.warning.iter().enumerate() {
            if w.number > 0 {
                let what = match i as u32 {
                    ffi::mjWARN_INERTIA => "inertia matrix too close to singular",
                    ffi::mjWARN_CONTACTFULL => "contact buffer full (raise nconmax)",
                    ffi::mjWARN_CNSTRFULL => "constraint buffer full (raise njmax)",
                    ffi::mjWARN_VGEOMFULL => "visual geom buffer full",
                    ffi::mjWARN_BADQPOS => "bad qpos (NaN/inf), simulation reset by MuJoCo",
                    ffi::mjWARN_BADQVEL => "bad qvel (NaN/inf), simulation reset by MuJoCo",
                    ffi::mjWARN_BADQACC => "bad qacc (NaN/inf), simulation reset by MuJoCo",
                    ffi::mjWARN_BADCTRL => "bad ctrl (NaN/inf)",
                    _ => "warning",
                };
                let info = w.lastinfo;
                return Err(MjError::Diverged(format!("{what} (info {info})")));
            }
        }
        if !d.time.is_finite() || self.qpos().iter().any(|v| !v.is_finite()) {
            return Err(MjError::Diverged("non-finite qpos".into()));
        }
        if self.qvel().iter().any(|v| !v.is_finite()) {
            return Err(MjError::Diverged("non-finite qvel".into()));
        }
        Ok(())
    }

    /// Clears MuJoCo's warning counters.
    pub fn clear_warnings(&mut self) {
        let d = unsafe { &mut *self.ptr };
        for w in d.warning.iter_mut() {
            w.number = 0;
            w.lastinfo = 0;
        }
    }

    /// Simulation time in seconds.
    pub fn time(&self) -> f64 {
        unsafe { (*self.ptr).time }
    }
    /// Sets the simulation time.
    pub fn set_time(&mut self, t: f64) {
        unsafe { (*self.ptr).time = t }
    }

    data_slice! {
        qpos, qpos_mut, Model::nq;
        qvel, qvel_mut, Model::nv;
        act, act_mut, Model::na;
        ctrl, ctrl_mut, Model::nu;
        qacc_warmstart, qacc_warmstart_mut, Model::nv;
        qfrc_bias, qfrc_bias_mut, Model::nv;
        qfrc_passive, qfrc_passive_mut, Model::nv;
        qfrc_applied, qfrc_applied_mut, Model::nv;
        qacc, qacc_mut, Model::nv;
        xfrc_applied, xfrc_applied_mut, |m: &Model| 6 * m.nbody();
        xpos, xpos_mut, |m: &Model| 3 * m.nbody();
        xquat, xquat_mut, |m: &Model| 4 * m.nbody();
        xmat, xmat_mut, |m: &Model| 9 * m.nbody();
        site_xpos, site_xpos_mut, |m: &Model| 3 * m.nsite();
        mocap_pos, mocap_pos_mut, |m: &Model| 3 * m.nmocap();
        site_xmat, site_xmat_mut, |m: &Model| 9 * m.nsite();
        geom_xpos, geom_xpos_mut, |m: &Model| 3 * m.ngeom();
        geom_xmat, geom_xmat_mut, |m: &Model| 9 * m.ngeom();
        cvel, cvel_mut, |m: &Model| 6 * m.nbody();
    }

    /// Number of detected contacts.
    pub fn ncon(&self) -> usize {
        unsafe { (*self.ptr).ncon as usize }
    }
    /// Number of active constraints.
    pub fn nefc(&self) -> usize {
        unsafe { (*self.ptr).nefc as usize }
    }
    /// Iterations the constraint solver took in the last step.
    pub fn solver_iter(&self) -> usize {
        unsafe { (*self.ptr).solver_iter as usize }
    }

    /// Contact `i` (0 ≤ i < ncon).
    pub fn contact(&self, i: usize) -> Contact {
        assert!(i < self.ncon());
        let c = unsafe { &*(*self.ptr).contact.add(i) };
        Contact {
            dist: c.dist,
            pos: c.pos,
            normal: [c.frame[0], c.frame[1], c.frame[2]],
            geom1: c.geom1 as usize,
            geom2: c.geom2 as usize,
            excluded: c.exclude != 0,
            efc_address: (c.efc_address >= 0).then_some(c.efc_address as usize),
        }
    }

    /// Normal force of contact `i` (0 when it makes none), from `d->efc_force`.
    pub fn contact_normal_force(&self, i: usize) -> f64 {
        let c = self.contact(i);
        match c.efc_address {
            Some(a) if a < self.nefc() => {
                let mut res = [0.0f64; 6];
                unsafe {
                    ffi::mj_contactForce(self.model.ptr, self.ptr, i as c_int, res.as_mut_ptr())
                };
                res[0]
            }
            _ => 0.0,
        }
    }

    /// Translational (3×nv) and rotational (3×nv) Jacobians of a site, row-major,
    /// written into caller-provided buffers (no allocation).
    pub fn jac_site(&self, site: usize, jacp: &mut [f64], jacr: &mut [f64]) {
        let nv = self.model.nv();
        assert!(jacp.len() >= 3 * nv && jacr.len() >= 3 * nv);
        unsafe {
            ffi::mj_jacSite(
                self.model.ptr,
                self.ptr,
                jacp.as_mut_ptr(),
                jacr.as_mut_ptr(),
                site as c_int,
            )
        };
    }

    /// `res = M · vec`, the joint-space inertia of the current state (after `mj_forward`)
    /// times `vec` (both nv long).
    pub fn mul_m(&self, vec: &[f64], res: &mut [f64]) {
        let nv = self.model.nv();
        assert!(vec.len() >= nv && res.len() >= nv);
        unsafe { ffi::mj_mulM(self.model.ptr, self.ptr, res.as_mut_ptr(), vec.as_ptr()) };
    }

    /// Copies the dynamic state (time, qpos, qvel, act, ctrl, qacc_warmstart, applied
    /// forces) from `src` without allocating: the cheap alternative to `mj_copyData`.
    pub fn copy_state_from(&mut self, src: &Data) {
        debug_assert!(Arc::ptr_eq(&self.model, &src.model));
        self.set_time(src.time());
        self.qpos_mut().copy_from_slice(src.qpos());
        self.qvel_mut().copy_from_slice(src.qvel());
        self.act_mut().copy_from_slice(src.act());
        self.ctrl_mut().copy_from_slice(src.ctrl());
        self.qacc_warmstart_mut()
            .copy_from_slice(src.qacc_warmstart());
        self.qfrc_applied_mut().copy_from_slice(src.qfrc_applied());
        self.xfrc_applied_mut().copy_from_slice(src.xfrc_applied());
        self.clear_warnings();
    }

    pub(crate) fn raw_mut(&mut self) -> *mut ffi::mjData {
        self.ptr
    }
}
