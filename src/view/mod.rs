//! `gpurt view`: a window that shows the render converging pass after pass (a sample over a band of rows, ~40 ms each) on the tracer's own device; the mouse moves the camera, keys save, print the camera, reset, show the diagnostic images and quit; edits of the scene, its files and the shaders re-render live.

pub mod accumulate;
pub mod orbit;

use crate::gpu::present::Presenter;
use crate::scene::{Camera, Scene};
use crate::watch::{Files, Message, Watched};
use crate::{image_io, Error, RenderOptions, Renderer};
use accumulate::Accumulation;
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

/// What `gpurt view` shows and where it saves.
pub struct ViewOptions {
    /// The window's title names it.
    pub name: String,
    /// The scene file, watched with its files and the renderer's shader folder (None: the
    /// built-in showcase; its shaders are watched still).
    pub scene_path: Option<PathBuf>,
    /// Where the save key writes (PNG or EXR by its extension).
    pub output: PathBuf,
    /// The render's options (the view traces uniform samples: adaptive sampling is off).
    pub render: RenderOptions,
}

/// Whether a window can be opened here: an X11 or Wayland display is named.
pub fn has_display() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"].iter().any(|v| std::env::var_os(v).is_some_and(|d| !d.is_empty()))
}

/// Opens the window and runs until it is closed (Escape, Q or the window's close button).
pub fn run(renderer: &Renderer, scene: Scene, opts: ViewOptions) -> Result<(), Error> {
    if !has_display() {
        return Err(Error::NoDisplay);
    }
    // Passes reuse the scene's preparation until the camera moves or an edit lands.
    renderer.keep_prepared();
    let event_loop = EventLoop::<Message>::with_user_event().build().map_err(|e| Error::Window(e.to_string()))?;
    let proxy = event_loop.create_proxy();
    let mut watched = Watched::new(move |msg| {
        let _ = proxy.send_event(msg);
    })?;
    let files = match &opts.scene_path {
        Some(p) => {
            let mut files = Files::new(p, renderer)?;
            files.record(&scene);
            Some(files)
        }
        None => None,
    };
    if let Some(f) = &files {
        watched.sync(f, false);
    }
    let mut app = App::new(renderer, scene, opts);
    app.live = Some(Live { files, watched });
    event_loop.run_app(&mut app).map_err(|e| Error::Window(e.to_string()))?;
    app.failed.map_or(Ok(()), Err)
}

/// What the view watches: the scene's files (None for the built-in showcase) and the watcher.
struct Live {
    files: Option<Files>,
    watched: Watched,
}

/// The mouse's drag in progress: which button is held.
#[derive(Clone, Copy)]
struct Drag {
    button: MouseButton,
}

struct App<'a> {
    renderer: &'a Renderer,
    scene: Scene,
    home: Camera,
    opts: ViewOptions,
    window: Option<Arc<Window>>,
    presenter: Option<Presenter>,
    acc: Accumulation,
    cursor: (f64, f64),
    drag: Option<Drag>,
    /// The last pass's time and rays, for the title.
    last_pass: (Duration, u64),
    failed: Option<Error>,
    live: Option<Live>,
    /// The camera the scene file gives (an edit that keeps it keeps the view's camera).
    file_camera: Camera,
    /// The last edit's error, shown in the title until an edit fixes it (passes wait meanwhile).
    error: Option<String>,
    /// The diagnostic image shown (`output::AOVS`), or None: the render.
    shown: Option<usize>,
}

impl<'a> App<'a> {
    fn new(renderer: &'a Renderer, scene: Scene, opts: ViewOptions) -> App<'a> {
        let settings = opts.render.overrides.applied(&scene.render);
        let acc = Accumulation::new(settings.width, settings.height, settings.samples);
        App {
            renderer,
            home: scene.camera.clone(),
            file_camera: scene.camera.clone(),
            scene,
            opts,
            window: None,
            presenter: None,
            acc,
            cursor: (0.0, 0.0),
            drag: None,
            last_pass: (Duration::ZERO, 0),
            failed: None,
            live: None,
            error: None,
            shown: None,
        }
    }

    fn fail(&mut self, event_loop: &ActiveEventLoop, e: Error) {
        self.failed = Some(e);
        event_loop.exit();
    }

    /// Starts the accumulation over (the camera moved).
    fn restart(&mut self, camera: Camera) {
        self.scene.camera = camera;
        self.acc = Accumulation::new(self.acc_width(), self.acc_height(), self.acc.samples());
        self.request_redraw();
    }

    fn acc_width(&self) -> u32 {
        self.opts.render.overrides.applied(&self.scene.render).width
    }

    fn acc_height(&self) -> u32 {
        self.opts.render.overrides.applied(&self.scene.render).height
    }

    fn request_redraw(&self) {
        if let Some(w) = &self.window {
            w.request_redraw();
        }
    }

    /// Traces the next pass, if any (none while an edit's error stands), and shows the estimate.
    fn frame(&mut self) -> Result<(), Error> {
        if let Some(pass) = self.acc.next().filter(|_| self.error.is_none()) {
            let opts = RenderOptions {
                sample_range: Some((pass.sample, pass.sample + 1)),
                region: Some(pass.region),
                ..self.opts.render
            };
            let start = Instant::now();
            let out = self.renderer.render(&self.scene, &opts, &mut |_, _| {})?;
            let took = start.elapsed();
            // Bands are sized by the trace alone: each pass also uploads the scene (prepared once
            // per camera: `Renderer::keep_prepared`), which more rows do not cost.
            let traced = if out.trace_time > Duration::ZERO { out.trace_time } else { took };
            self.acc.add(pass, &out.image, traced);
            if let Some(aov) = &out.aov {
                self.acc.add_aov(pass, aov);
            }
            self.last_pass = (took, out.stats.n_rays);
        }
        self.show()
    }

    fn show(&mut self) -> Result<(), Error> {
        let max_depth = self.opts.render.overrides.applied(&self.scene.render).max_depth;
        let image = match self.shown {
            Some(k) => self.acc.aov_image(k, max_depth),
            None => self.acc.estimate(),
        };
        let encoder = crate::srgb::Encoder::new();
        let rgba: Vec<u8> =
            image.pixels.iter().flat_map(|p| [encoder.encode(p[0]), encoder.encode(p[1]), encoder.encode(p[2]), 255]).collect();
        let ctx = self.renderer.open()?.ok_or_else(|| Error::Window("the CPU reference has no window".into()))?;
        if let Some(presenter) = &mut self.presenter {
            presenter.show(ctx, &rgba, image.width, image.height)?;
        }
        if let Some(w) = &self.window {
            w.set_title(&self.title());
        }
        Ok(())
    }

    /// The window's title: the scene, samples reached, the last pass's time and ray rate; or
    /// the last edit's error.
    fn title(&self) -> String {
        if let Some(e) = &self.error {
            return format!("gpurt view: {} | error: {e}", self.opts.name);
        }
        let (took, rays) = self.last_pass;
        let rate = rays as f64 / took.as_secs_f64().max(1e-9) / 1e6;
        let shown = self.shown.map_or(String::new(), |k| format!(" | showing {}", crate::output::AOVS[k].0));
        format!(
            "gpurt view: {}{shown} | {}/{} samples | {:.0} ms/pass | {rate:.1} Mrays/s",
            self.opts.name,
            self.acc.samples_done(),
            self.acc.samples(),
            took.as_secs_f64() * 1e3
        )
    }

    /// Writes the accumulation so far where `--output` says (atomically, as `render` does).
    fn save(&self) -> Result<(), Error> {
        image_io::save(&self.acc.estimate(), &self.opts.output)?;
        crate::errln!(
            "saved {} ({} of {} samples)",
            crate::console::shown(&self.opts.output),
            self.acc.samples_done(),
            self.acc.samples()
        );
        Ok(())
    }

    fn key(&mut self, event_loop: &ActiveEventLoop, key: &Key) {
        let result = match key.as_ref() {
            Key::Named(NamedKey::Escape) | Key::Character("q") => {
                event_loop.exit();
                Ok(())
            }
            Key::Character("s") => self.save(),
            Key::Character("p") => {
                crate::outln!("{}", orbit::toml(&self.scene.camera));
                Ok(())
            }
            Key::Character("r") => {
                self.restart(self.home.clone());
                Ok(())
            }
            // 1: the render; 2-5: hit_id, shadow, depth, cut (traced from then on: a restart).
            Key::Character(c @ ("1" | "2" | "3" | "4" | "5")) => {
                let k = c.parse::<usize>().unwrap_or(1);
                self.shown = (k > 1).then(|| k - 2);
                if self.opts.render.aov != self.shown.is_some() {
                    self.opts.render.aov = self.shown.is_some();
                    self.restart(self.scene.camera.clone());
                }
                self.show()
            }
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.fail(event_loop, e);
        }
    }

    fn cursor_moved(&mut self, to: (f64, f64)) {
        let (dx, dy) = (to.0 - self.cursor.0, to.1 - self.cursor.1);
        self.cursor = to;
        let Some(drag) = self.drag else { return };
        let camera = match drag.button {
            MouseButton::Left => orbit::orbit(&self.scene.camera, dx, dy),
            MouseButton::Right | MouseButton::Middle => orbit::pan(&self.scene.camera, dx, dy, self.acc_height() as f64),
            _ => return,
        };
        self.restart(camera);
    }
}

impl App<'_> {
    /// Re-reads what `changed` touched (the scene and its files, the shaders) and starts over;
    /// an error keeps the last good scene, pipeline and image and is shown until fixed.
    fn reload(&mut self, changed: &BTreeSet<PathBuf>, rewatch: bool) -> Result<(), Error> {
        let (scene_changed, shader_changed) = match self.live.as_ref().and_then(|l| l.files.as_ref()) {
            Some(files) => files.touched(changed),
            None => (false, true),
        };
        if scene_changed {
            let path = self.opts.scene_path.clone().unwrap_or_default();
            let mut scene = crate::scene::load_file(&path)?;
            if let Some(live) = &mut self.live {
                if let Some(files) = &mut live.files {
                    files.record(&scene);
                    live.watched.sync(files, rewatch);
                }
            }
            // The file's camera, unless the edit left it as it was: then the view's stays.
            let file_camera = scene.camera.clone();
            if file_camera == self.file_camera {
                scene.camera = self.scene.camera.clone();
            } else {
                self.home = file_camera.clone();
            }
            self.file_camera = file_camera;
            self.scene = scene;
        }
        if shader_changed {
            self.renderer.reload_shaders(&self.scene, &self.opts.render)?;
        }
        Ok(())
    }

    /// A batch of file events: reload if one is relevant, say how it went.
    fn changed(&mut self, paths: &[PathBuf]) {
        let mut batch = BTreeSet::new();
        let mut rewatch = false;
        match self.live.as_ref().map(|l| l.files.as_ref()) {
            Some(Some(files)) => files.sort(paths, &mut batch, &mut rewatch),
            // The showcase: only the shader folder.
            _ => batch.extend(paths.iter().filter(|p| p.extension().is_some_and(|e| e == "wgsl")).cloned()),
        }
        if batch.is_empty() {
            return;
        }
        let names: Vec<String> = batch.iter().filter_map(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned()).collect();
        match self.reload(&batch, rewatch) {
            Ok(()) => {
                crate::errln!("reloaded ({} changed)", names.join(", "));
                self.error = None;
                self.restart(self.scene.camera.clone());
            }
            Err(e) => {
                crate::errln!("error: {e}\n(viewing; the last good image stays)");
                self.error = Some(e.to_string().lines().next().unwrap_or_default().to_string());
            }
        }
        if let Some(w) = &self.window {
            w.set_title(&self.title());
            let (width, height) = (self.acc_width(), self.acc_height());
            if w.inner_size() != winit::dpi::PhysicalSize::new(width, height) {
                let _ = w.request_inner_size(winit::dpi::PhysicalSize::new(width, height));
            }
        }
    }
}

impl ApplicationHandler<Message> for App<'_> {
    fn user_event(&mut self, _: &ActiveEventLoop, msg: Message) {
        match msg {
            Message::Changed(paths) => self.changed(&paths),
            Message::WatchFailed(e) => crate::errln!("warning: file watching: {e}"),
            Message::Quit => {}
        }
    }

    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_some() {
            return;
        }
        let (w, h) = (self.acc_width(), self.acc_height());
        let attributes = Window::default_attributes()
            .with_title(self.title())
            .with_inner_size(winit::dpi::PhysicalSize::new(w, h))
            .with_resizable(false);
        let window = match event_loop.create_window(attributes) {
            Ok(w) => Arc::new(w),
            Err(e) => return self.fail(event_loop, Error::Window(e.to_string())),
        };
        let presenter = self.renderer.open().and_then(|ctx| {
            let ctx = ctx.ok_or_else(|| Error::Window("the CPU reference has no window".into()))?;
            let size = window.inner_size();
            Ok(Presenter::new(ctx, window.clone().into(), size.width, size.height)?)
        });
        match presenter {
            Ok(p) => self.presenter = Some(p),
            Err(e) => return self.fail(event_loop, e),
        }
        self.window = Some(window);
        self.request_redraw();
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.frame() {
                    self.fail(event_loop, e);
                }
            }
            WindowEvent::Resized(size) => {
                if let (Some(p), Ok(Some(ctx))) = (&mut self.presenter, self.renderer.open()) {
                    p.resize(ctx, size.width, size.height);
                }
                self.request_redraw();
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed && !event.repeat => {
                self.key(event_loop, &event.logical_key);
            }
            WindowEvent::MouseInput { state, button, .. } => {
                self.drag = (state == ElementState::Pressed).then_some(Drag { button });
            }
            WindowEvent::CursorMoved { position, .. } => self.cursor_moved((position.x, position.y)),
            WindowEvent::MouseWheel { delta, .. } => {
                let steps = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                self.restart(orbit::dolly(&self.scene.camera, steps));
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        // Passes follow one another while samples are missing; then the loop waits for input.
        if self.acc.next().is_some() && self.error.is_none() {
            event_loop.set_control_flow(ControlFlow::Poll);
            self.request_redraw();
        } else {
            event_loop.set_control_flow(ControlFlow::Wait);
        }
    }
}
