//! `gpurt watch`: render, then re-render whenever the shaders, the scene file or a file it uses
//! changes, keeping the last good scene, pipeline and image whenever an edit is broken.

use crate::scene::Scene;
use crate::shader::ShaderSource;
use crate::{errln, image_io, outln, Error, Overrides, RenderOptions, Renderer};
use notify::RecursiveMode;
use notify_debouncer_full::{new_debouncer, DebounceEventResult};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender};
use std::time::{Duration, Instant};

/// What `gpurt watch` was asked to do.
#[derive(Debug, Clone)]
pub struct WatchOptions {
    pub scene: PathBuf,
    pub output: PathBuf,
    pub overrides: Overrides,
    /// Factor on the scene's width and height, for quick previews.
    pub scale: f64,
}

/// What wakes the watch loop.
#[derive(Debug)]
pub enum Message {
    Changed(Vec<PathBuf>),
    WatchFailed(String),
    Quit,
}

/// How long a burst of file events may last and still cause a single re-render.
const DEBOUNCE: Duration = Duration::from_millis(30);

fn ms(d: Duration) -> String {
    format!("{:.0} ms", d.as_secs_f64() * 1e3)
}

fn absolute(path: &Path) -> PathBuf {
    let joined = if path.is_absolute() { path.to_path_buf() } else { std::env::current_dir().unwrap_or_default().join(path) };
    // The file may be mid-rename; its folder exists.
    match (joined.parent().and_then(|p| p.canonicalize().ok()), joined.file_name()) {
        (Some(dir), Some(name)) => dir.join(name),
        _ => joined,
    }
}

/// The files a watched render depends on: the scene file, every file the last good scene read,
/// and the shader folder (`gpurt watch`, and `gpurt view` live).
pub struct Files {
    pub scene_path: PathBuf,
    pub shader_dir: Option<PathBuf>,
    pub scene_files: BTreeSet<PathBuf>,
}

impl Files {
    /// The scene file (any path) and the shaders `renderer` reads, before any scene loaded.
    pub fn new(scene: &Path, renderer: &Renderer) -> Result<Files, Error> {
        let shader_dir = match renderer.shaders() {
            Some(ShaderSource::Dir(d)) => Some(d.canonicalize().map_err(|e| Error::Watch(format!("{}: {e}", d.display())))?),
            _ => None,
        };
        let scene_path = absolute(scene);
        Ok(Files { scene_files: BTreeSet::from([scene_path.clone()]), scene_path, shader_dir })
    }

    /// The files `scene` (just loaded from `scene_path`) read.
    pub fn record(&mut self, scene: &Scene) {
        let dir = self.scene_path.parent().map(Path::to_path_buf).unwrap_or_default();
        self.scene_files = scene.textures.iter().map(|t| absolute(&dir.join(&t.file))).collect();
        self.scene_files.extend(scene.mesh_files.iter().map(|f| absolute(f)));
        self.scene_files.insert(self.scene_path.clone());
    }

    /// Whether `changed` holds a scene file, and whether it holds a shader.
    pub fn touched(&self, changed: &BTreeSet<PathBuf>) -> (bool, bool) {
        let scene = changed.iter().any(|p| self.scene_files.contains(p));
        let shader = changed.iter().any(|p| self.shader_dir.as_ref().is_some_and(|d| p.starts_with(d)));
        (scene, shader)
    }

    /// The folders to watch: the shader folder (recursively), the folder of every scene file and
    /// that folder's parent, so a folder deleted and made again is seen (and watched again).
    fn watch_dirs(&self) -> Vec<(PathBuf, RecursiveMode)> {
        let mut dirs: Vec<(PathBuf, RecursiveMode)> = Vec::new();
        if let Some(d) = &self.shader_dir {
            dirs.push((d.clone(), RecursiveMode::Recursive));
        }
        let parents: BTreeSet<PathBuf> = self.scene_files.iter().filter_map(|f| f.parent().map(Path::to_path_buf)).collect();
        let grandparents: BTreeSet<PathBuf> = parents.iter().filter_map(|p| p.parent().map(Path::to_path_buf)).collect();
        dirs.extend(parents.into_iter().chain(grandparents).map(|p| (p, RecursiveMode::NonRecursive)));
        dirs.retain(|(d, _)| d.is_dir());
        dirs
    }

    /// Whether `p` is a folder on the way to a scene file (its removal or return means watching
    /// again and re-reading the scene).
    fn holds_scene_files(&self, p: &Path) -> bool {
        self.scene_files.iter().any(|f| f != p && f.starts_with(p))
    }

    /// Adds the relevant ones of the event `paths` to `batch` (a scene file, a WGSL file of the
    /// shader folder; the scene itself where a folder on its way changed, and then `rewatch`).
    pub fn sort(&self, paths: &[PathBuf], batch: &mut BTreeSet<PathBuf>, rewatch: &mut bool) {
        let relevant = |p: &PathBuf| {
            self.scene_files.contains(p)
                || self.shader_dir.as_ref().is_some_and(|d| p.starts_with(d) && p.extension().is_some_and(|e| e == "wgsl"))
        };
        for p in paths.iter().map(|p| absolute(p)) {
            if self.holds_scene_files(&p) {
                *rewatch = true;
                batch.insert(self.scene_path.clone());
            } else if relevant(&p) {
                batch.insert(p);
            }
        }
    }
}

struct Session<'a> {
    renderer: &'a Renderer,
    opts: WatchOptions,
    files: Files,
    /// The last scene that loaded.
    scene: Option<Scene>,
}

impl Session<'_> {
    fn load_scene(&mut self) -> Result<(), Error> {
        let mut scene = crate::scene::load_file(&self.opts.scene)?;
        self.opts.overrides.apply(&mut scene);
        let scale = |v: u32| ((v as f64 * self.opts.scale).round() as u32).max(1);
        scene.render.width = scale(scene.render.width);
        scene.render.height = scale(scene.render.height);
        self.files.record(&scene);
        self.scene = Some(scene);
        Ok(())
    }

    /// Re-renders after `changed` (None: the first render). Errors leave the last good image.
    fn update(&mut self, changed: Option<&BTreeSet<PathBuf>>) -> Result<String, Error> {
        let start = Instant::now();
        let (scene_changed, shader_changed) = changed.map_or((true, true), |c| self.files.touched(c));
        if scene_changed || self.scene.is_none() {
            self.load_scene()?;
        }
        let reload = start.elapsed();
        let Some(scene) = &self.scene else { return Ok(String::new()) };
        // Render's output checks, again after every edit: the scene may now read the output (a
        // texture named like it), which an overwrite would destroy; or it is a FIFO now.
        image_io::check_output(&self.opts.output, &scene.input_files(Some(&self.opts.scene)))?;
        let opts = RenderOptions::default();
        let mut pipeline = Duration::ZERO;
        if shader_changed && changed.is_some() {
            let start = Instant::now();
            self.renderer.reload_shaders(scene, &opts)?;
            pipeline = start.elapsed();
        }
        let out = self.renderer.render(scene, &opts, &mut |_, _| {})?;
        image_io::save(&out.image, &self.opts.output)?;
        let what = match changed {
            None => "initial".to_string(),
            Some(c) => {
                c.iter()
                    .map(|p| p.file_name().map_or(p.display().to_string(), |n| n.to_string_lossy().into_owned()))
                    .collect::<Vec<_>>()
                    .join(", ")
                    + " changed"
            }
        };
        let warn = out.stats.bugs().map(|b| format!(" ({b})")).unwrap_or_default();
        Ok(format!(
            "rendered {} ({what}): reload {}, pipeline {}, render {}, total {}{warn}",
            crate::console::shown(&self.opts.output),
            ms(reload),
            ms(pipeline + out.compile_time),
            ms(out.total_time),
            ms(start.elapsed())
        ))
    }
}

/// Where the last good image is, for a message: it may have been deleted since.
pub fn last_image(output: &Path, written: bool) -> String {
    match (written, output.is_file()) {
        (false, _) => "no image written yet".into(),
        (true, true) => format!("the last good image stays in {}", crate::console::shown(output)),
        (true, false) => format!("the last image written to {} is gone (removed since)", crate::console::shown(output)),
    }
}

/// Runs the watch loop until `Message::Quit` arrives on `rx` (file events are sent on `tx`);
/// every outcome is one line on stdout (renders) or
/// stderr (errors). Only a failure to watch at all, or of the device, ends it with an error.
/// Returns whether an image was written.
pub fn run(renderer: &Renderer, opts: WatchOptions, tx: Sender<Message>, rx: Receiver<Message>) -> Result<bool, Error> {
    let files = Files::new(&opts.scene, renderer)?;
    let mut session = Session { renderer, files, opts, scene: None };
    let mut watched = Watched::new(move |msg| {
        let _ = tx.send(msg);
    })?;
    let mut changed: Option<BTreeSet<PathBuf>> = None;
    let mut written = false;
    let mut rewatch = false;
    loop {
        // Watch before rendering, and again for files the new scene uses, before reporting: an
        // edit made right after a report is always seen.
        watched.sync(&session.files, std::mem::take(&mut rewatch));
        let result = session.update(changed.as_ref());
        watched.sync(&session.files, false);
        report(result, changed.is_none(), &mut written, &session)?;
        match next_batch(&rx, &session, &mut rewatch)? {
            Some(batch) => changed = Some(batch),
            None => return Ok(written),
        }
    }
}

/// The file watcher (its events handed to a callback as `Message`s) and the folders it watches.
pub struct Watched {
    debouncer: notify_debouncer_full::Debouncer<notify::RecommendedWatcher, notify_debouncer_full::RecommendedCache>,
    dirs: Vec<PathBuf>,
}

impl Watched {
    /// A watcher whose debounced events go to `send` (from the watcher's thread).
    pub fn new(send: impl Fn(Message) + Send + 'static) -> Result<Watched, Error> {
        let debouncer = new_debouncer(DEBOUNCE, Some(Duration::from_millis(10)), move |result: DebounceEventResult| {
            send(match result {
                Ok(events) => Message::Changed(events.into_iter().flat_map(|e| e.event.paths).collect()),
                Err(errors) => Message::WatchFailed(errors.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; ")),
            });
        })
        .map_err(|e| Error::Watch(format!("cannot watch files: {e}")))?;
        Ok(Watched { debouncer, dirs: Vec::new() })
    }

    /// Watches every folder `files` needs; `afresh` where a folder went away or came back:
    /// its old watch is dead, so every folder is watched again.
    pub fn sync(&mut self, files: &Files, afresh: bool) {
        if afresh {
            for dir in self.dirs.drain(..) {
                let _ = self.debouncer.unwatch(&dir);
            }
        }
        for (dir, mode) in files.watch_dirs() {
            if !self.dirs.contains(&dir) {
                match self.debouncer.watch(&dir, mode) {
                    Ok(()) => self.dirs.push(dir),
                    Err(e) => errln!("warning: cannot watch {}: {e}", dir.display()),
                }
            }
        }
    }
}

/// Reports one update: its line, or its error. A device failure ends the watch; an output render
/// would refuse is refused at the start too (exit 2); otherwise the last good image stays and
/// watching goes on.
fn report(result: Result<String, Error>, first: bool, written: &mut bool, session: &Session) -> Result<(), Error> {
    match result {
        Ok(line) if !line.is_empty() => {
            *written = true;
            outln!("{line}")
        }
        Ok(_) => {}
        Err(Error::Gpu(e))
            if !matches!(
                e,
                crate::gpu::GpuError::Shader(_) | crate::gpu::GpuError::Pipeline(_) | crate::gpu::GpuError::TooLarge { .. }
            ) =>
        {
            return Err(Error::Gpu(e));
        }
        Err(e @ Error::Output(image_io::OutputError::Refused { .. })) if first => return Err(e),
        Err(e) => errln!("error: {e}\n(watching; {})", last_image(&session.opts.output, *written)),
    }
    Ok(())
}

/// Waits for a relevant change: a burst (or changes during the render) is one update. None:
/// stop. `rewatch` is set where a folder holding the scene's files changed.
fn next_batch(rx: &Receiver<Message>, session: &Session, rewatch: &mut bool) -> Result<Option<BTreeSet<PathBuf>>, Error> {
    let mut batch = BTreeSet::new();
    while batch.is_empty() {
        let mut msgs = vec![rx.recv().map_err(|_| Error::Watch("the event channel closed".into()))?];
        msgs.extend(rx.try_iter());
        for msg in msgs {
            match msg {
                Message::Quit => return Ok(None),
                Message::WatchFailed(e) => errln!("warning: file watching: {e}"),
                Message::Changed(paths) => session.files.sort(&paths, &mut batch, rewatch),
            }
        }
    }
    Ok(Some(batch))
}
