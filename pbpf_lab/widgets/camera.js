// The student's own camera (pbpf_lab.widgets.BrowserCamera): a frame taken in the browser
// (getUserMedia), drawn on a canvas, sent to the kernel as a gray PGM file. What went wrong is
// sent too, by its DOMException name: the kernel says it in the explorer's status line.

const FIRST_FRAME_TIMEOUT_MS = 5000;

function firstFrame(video) {
  // Resolves once the video has a picture (its size is known), or after the timeout.
  return new Promise((resolve) => {
    if (video.videoWidth > 0 && video.readyState >= 2) return resolve();
    const timer = setTimeout(resolve, FIRST_FRAME_TIMEOUT_MS);
    video.addEventListener("loadeddata", () => { clearTimeout(timer); resolve(); },
                           {once: true});
  });
}

function toPGM(image) {
  // The frame as a binary PGM, gray by OpenCV's weights (ITU-R BT.601): detection works on
  // gray, and it needs no encoder (about 20 ms for 640 x 480 here); the kernel
  // reads it as it reads any uploaded image file.
  const {width: w, height: h, data} = image;
  const header = new TextEncoder().encode(`P5\n${w} ${h}\n255\n`);
  const out = new Uint8Array(header.length + w * h);
  out.set(header);
  for (let i = 0, j = header.length; i < data.length; i += 4, j++) {
    out[j] = (299 * data[i] + 587 * data[i + 1] + 114 * data[i + 2] + 500) / 1000;
  }
  return out;
}

function render({model, el}) {
  const box = document.createElement("div");
  box.className = "pbpf-camera";
  box.style.cssText = "display: flex; align-items: center; gap: 6px; flex-wrap: wrap";
  const take = document.createElement("button");
  take.className = "jupyter-button widget-button pbpf-camera-take";
  const icon = document.createElement("i");
  icon.className = "fa fa-camera";  // the icon font ipywidgets' buttons use
  take.append(icon, " " + model.get("description"));
  take.title = "take a picture with this browser's camera and detect in it";
  const stop = document.createElement("button");
  stop.className = "jupyter-button widget-button pbpf-camera-stop";
  stop.textContent = "stop camera";
  stop.style.display = "none";
  const video = document.createElement("video");
  video.muted = true;
  video.playsInline = true;
  video.style.cssText = "width: 96px; height: 72px; background: #222; display: none";
  const note = document.createElement("span");
  note.className = "pbpf-camera-note";
  note.style.cssText = "font-size: 12px; color: #555";
  box.append(take, video, stop, note);
  el.appendChild(box);

  let stream = null, disposed = false, busy = false;

  function release() {
    if (stream) stream.getTracks().forEach((t) => t.stop());
    stream = null;
    video.srcObject = null;
    video.style.display = stop.style.display = "none";
  }

  function problem(name, message) {
    note.textContent = "";
    model.send({type: "error", name: String(name), message: String(message || ""),
                origin: location.origin});
  }

  async function capture() {
    if (busy) return;
    busy = true;
    take.disabled = true;
    try {
      if (!window.isSecureContext || !navigator.mediaDevices ||
          !navigator.mediaDevices.getUserMedia) {
        return problem("InsecureContext", "navigator.mediaDevices is not offered");
      }
      if (!stream) {
        const started = performance.now();
        note.textContent = "starting the camera...";
        let s;
        try {
          s = await navigator.mediaDevices.getUserMedia(
            {video: {width: {ideal: 640}, height: {ideal: 480}}, audio: false});
        } catch (error) {
          return problem(error.name || "Error", error.message);
        }
        if (disposed) {  // the page or the cell went away while the browser was asking
          s.getTracks().forEach((t) => t.stop());
          return;
        }
        stream = s;
        video.srcObject = stream;
        video.style.display = stop.style.display = "";
        await video.play().catch(() => {});
        await firstFrame(video);
        box.dataset.startMs = (performance.now() - started).toFixed(0);  // the device's time
        if (disposed) return release();
      }
      const w = video.videoWidth, h = video.videoHeight;
      if (!w || !h) return problem("EmptyFrame", `the camera gave a ${w} x ${h} frame`);
      const t0 = performance.now();
      const canvas = document.createElement("canvas");
      canvas.width = w;
      canvas.height = h;
      const ctx = canvas.getContext("2d", {willReadFrequently: true});
      ctx.drawImage(video, 0, 0, w, h);
      note.textContent = "sending...";
      const bytes = toPGM(ctx.getImageData(0, 0, w, h));
      box.dataset.encodeMs = (performance.now() - t0).toFixed(1);
      if (disposed) return release();
      // send(content, callbacks, buffers): the bytes go as a binary buffer, not as JSON.
      model.send({type: "frame", width: w, height: h, mime: "image/x-portable-graymap"},
                 undefined, [bytes.buffer]);
      note.textContent = `${w} x ${h} sent`;
    } finally {
      busy = false;
      take.disabled = false;
    }
  }

  take.addEventListener("click", capture);
  stop.addEventListener("click", () => { release(); note.textContent = "camera stopped"; });
  // The camera's light goes off with the view (a closed tab, a re-run cell).
  return () => { disposed = true; release(); };
}

export default { render };
