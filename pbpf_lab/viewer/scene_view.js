// The live 3D view (pbpf_lab.viewer.SceneView): meshcat's viewer (three.js) in the page,
// fed over the widget's own channel, so it works wherever widgets do (JupyterLab, Voila,
// Binder, JupyterHub) with no server and no port.
//
// State: `_commands` is the whole scene as meshcat commands (msgpack, each prefixed by its
// length, uint32 little-endian), `_frame` what a slider changed since: the surface's heights
// (float32, one per vertex), the commands of the markers and paths, a caption. The surface
// is updated in place (heights, colours through `_lut`, normals); nothing else is rebuilt.

const LOAD_TIMEOUT_MS = 60000;

// meshcat's bundle (0.85 MB) is asked of the kernel once per page, not carried by every view.
function loadMeshCat(model) {
  if (globalThis.__pbpfMeshCat) return globalThis.__pbpfMeshCat;
  const loading = new Promise((resolve, reject) => {
    const timer = setTimeout(() => done(new Error("the kernel did not send meshcat's viewer")),
                             LOAD_TIMEOUT_MS);
    function done(error, value) {
      clearTimeout(timer);
      model.off("msg:custom", onMessage);
      if (error) { globalThis.__pbpfMeshCat = null; reject(error); } else resolve(value);
    }
    function onMessage(msg, buffers) {
      if (!msg || msg.type !== "viewer_js" || !buffers || !buffers.length) return;
      const url = URL.createObjectURL(new Blob([buffers[0]], {type: "text/javascript"}));
      const script = document.createElement("script");
      script.src = url;
      script.onload = () => {
        URL.revokeObjectURL(url);
        const MeshCat = self.MeshCat;
        delete self.MeshCat;
        MeshCat ? done(null, MeshCat) : done(new Error("meshcat's viewer did not define itself"));
      };
      script.onerror = () => done(new Error("meshcat's viewer did not load"));
      document.head.appendChild(script);
    }
    model.on("msg:custom", onMessage);
    model.send({type: "viewer_js"});
  });
  globalThis.__pbpfMeshCat = loading;
  return loading;
}

function bytesOf(view) {
  // A copy at offset 0: meshcat's msgpack decoder views Float32Arrays on its input's buffer,
  // which needs 4-byte alignment.
  return new Uint8Array(view.buffer.slice(view.byteOffset, view.byteOffset + view.byteLength));
}

function replay(viewer, view) {
  if (!view || !view.byteLength) return;
  const all = bytesOf(view);
  const lengths = new DataView(all.buffer);
  for (let i = 0; i + 4 <= all.length;) {
    const n = lengths.getUint32(i, true);
    viewer.handle_command_bytearray(all.slice(i + 4, i + 4 + n));
    i += 4 + n;
  }
}

function surfaceOf(viewer) {
  const node = viewer.scene_tree.find(["meshcat", "pbpf", "surface", "<object>"]);
  return node.object && node.object.geometry ? node.object : null;
}

function setHeights(viewer, view, top, lut) {
  const mesh = surfaceOf(viewer);
  if (!mesh || !view || !view.byteLength) return;
  const z = new Float32Array(bytesOf(view).buffer);
  const geometry = mesh.geometry;
  const position = geometry.attributes.position, color = geometry.attributes.color;
  if (position.count !== z.length) return;
  let lo = Infinity;
  for (let i = 0; i < z.length; i++) lo = Math.min(lo, z[i]);
  const n = lut.length / 3, span = top > lo ? top - lo : 1;
  for (let i = 0; i < z.length; i++) {
    position.array[3 * i + 2] = z[i];
    if (color) {
      // As matplotlib maps [lo, top] onto its colormap's entries (pbpf_lab.viewer.geometry).
      const t = Math.min(Math.max((z[i] - lo) / span, 0), 1);
      const k = 3 * Math.min(Math.floor(t * n), n - 1);
      color.array[3 * i] = lut[k] / 255;
      color.array[3 * i + 1] = lut[k + 1] / 255;
      color.array[3 * i + 2] = lut[k + 2] / 255;
    }
  }
  position.needsUpdate = true;
  if (color) color.needsUpdate = true;
  geometry.computeVertexNormals();
  geometry.computeBoundingSphere();
}

async function render({model, el}) {
  const box = document.createElement("div");
  box.className = "pbpf-scene-view";
  box.style.cssText = "position: relative; width: 100%; overflow: hidden; " +
                      `height: ${model.get("height_px")}px`;
  const caption = document.createElement("div");
  caption.className = "pbpf-scene-caption";
  caption.style.cssText = "position: absolute; left: 8px; bottom: 6px; font: 12px sans-serif;" +
                          " color: #333; background: rgba(255,255,255,0.7); padding: 1px 4px;" +
                          " pointer-events: none";
  el.appendChild(box);
  let MeshCat;
  try {
    MeshCat = await loadMeshCat(model);
  } catch (error) {
    box.textContent = `The 3D view could not load: ${error.message}. Run the cell again.`;
    return;
  }
  // Our own renderer, without antialiasing and shadows (meshcat's default has both): on a
  // machine drawing WebGL in software they double the cost of each frame (measured 26 ms
  // against 49-75 ms for 968 x 480, docs/viewer.md), and the view redraws with every slider.
  const renderer = new MeshCat.THREE.WebGLRenderer({antialias: false, alpha: true});
  box.appendChild(renderer.domElement);
  // Its own loop not started (false): frames are drawn on demand, below.
  const viewer = new MeshCat.Viewer(box, false, renderer);
  box.appendChild(caption);
  box.pbpfViewer = viewer;  // for the browser tests: the scene as the page holds it

  // meshcat sizes its canvas to the window's height; here it fills the widget's box.
  const resize = viewer.set_3d_pane_size.bind(viewer);
  viewer.set_3d_pane_size = (w, h) => resize(w || box.clientWidth || 600,
                                             h || box.clientHeight || 400);
  const sizer = new ResizeObserver(() => viewer.set_3d_pane_size());
  sizer.observe(box);

  // Draw on demand, and only while seen. meshcat's loop asks for every animation frame even
  // when nothing changed; here a frame is asked for when something changes (a frame from the
  // kernel, the camera dragged, a resize, an animation playing), so an idle view costs
  // nothing and a hidden one draws nothing.
  let seen = true, disposed = false, pending = null, queued = false, scheduled = false;
  function schedule() {
    if (!scheduled && !disposed) {
      scheduled = true;
      requestAnimationFrame(tick);
    }
  }
  function tick() {
    scheduled = false;
    if (disposed || !seen) return;
    if (queued) {  // the latest frame only, applied just before it is drawn
      queued = false;
      applyFrame();
    }
    viewer.animator.update();
    if (viewer.needs_render) {
      viewer.render();
      if (pending !== null) {  // the frame the kernel sent is now on the canvas
        box.dataset.frame = String(pending);
        pending = null;
      }
    }
    if (viewer.animator.playing) schedule();
  }
  const setDirty = viewer.set_dirty.bind(viewer);
  viewer.set_dirty = () => { setDirty(); schedule(); };
  viewer.animate = schedule;  // what meshcat calls to (re)start its loop
  const play = viewer.animator.play.bind(viewer.animator);
  viewer.animator.play = () => { play(); schedule(); };
  const watcher = new IntersectionObserver((entries) => {
    seen = entries[entries.length - 1].isIntersecting;
    if (seen) schedule();  // draws only if something changed while it was not seen
  });
  watcher.observe(box);

  const lut = () => bytesOf(model.get("_lut") || new DataView(new ArrayBuffer(0)));
  function applyFrame() {
    const frame = model.get("_frame") || {};
    if (frame.seq === undefined) return;
    setHeights(viewer, frame.heights, frame.top, lut());
    replay(viewer, frame.commands);
    caption.textContent = frame.caption || "";
    box.pbpfMeta = frame.meta || {};  // the numbers behind the frame, for the browser tests
    pending = frame.seq;
    viewer.set_dirty();
  }
  function applyScene() {
    replay(viewer, model.get("_commands"));
    caption.textContent = "";
    box.dataset.scene = String(model.get("_scene_seq"));
    applyFrame();
    viewer.set_dirty();
  }
  applyScene();
  viewer.set_3d_pane_size();
  // The sequence number, not the bytes: a scene sent again unchanged is still a new scene.
  model.on("change:_scene_seq", applyScene);
  // A frame is applied in the next animation frame, not in the message's task: the page's
  // other widgets (the 2D picture sent just before) update first, and frames that come
  // faster than they can be drawn are skipped.
  const queueFrame = () => { queued = true; schedule(); };
  model.on("change:_frame", queueFrame);

  return () => {
    disposed = true;
    model.off("change:_scene_seq", applyScene);
    model.off("change:_frame", queueFrame);
    sizer.disconnect();
    watcher.disconnect();
    viewer.set_3d_pane_size = () => {};  // meshcat's window resize listener stays behind
    // Browsers keep a few WebGL contexts per page: give this one back.
    viewer.renderer.dispose();
    viewer.renderer.forceContextLoss();
  };
}

export default { render };
