"""The page's half of :class:`~sketchrig_nb.widgets.Webcam`: an anywidget ES module.

Kept apart from the Python so each reads on its own. The model (one per
page, whatever the number of views) owns the camera: ``initialize`` watches
``running`` and opens the camera with ``getUserMedia``. Each camera frame
(``requestVideoFrameCallback``, or a timer at ``fps`` where the browser
lacks it), thinned to ``fps``, is drawn into an offscreen canvas of
``width`` x ``height``, encoded and sent as a binary buffer.

At most one frame is in flight. A camera frame that arrives while the
kernel has not acknowledged the last one is held (drawn into a second
canvas) and sent when the acknowledgement comes; a newer one replaces it,
and the one replaced is dropped (counted). So nothing queues: the frame
sent is always the newest, and it waited at most one camera interval. (Not
holding one, only the first frame captured after the acknowledgement went,
and a trip of a little over one interval halved the rate.) Latency counts
from each frame's capture (``metadata.captureTime``). The
acknowledgement (a custom message with the frame's id) comes as the kernel
takes the frame up: capture-to-ack is the way there. What a person sees
comes later: a consumer that shows something made
from a frame (the PuppetTool's mesh) tells the page when that reached it
(``Webcam.mesh_shown``, a ``"shown"`` message with the frame's id), and the
page counts capture-to-mesh from the capture times it keeps. Both figures'
medians and 95th percentiles ride on the next frame. Views show a preview
of the stream and the status sentence.
"""

ESM = r"""
const ACK_TIMEOUT_MS = 5000;   // an acknowledgement this late is lost (the kernel restarted): send again
const KEEP = 600;              // latencies kept for the median and the 95th percentile
const CAPTURES = 64;           // capture times kept for the frames whose mesh may yet be shown
const cameras = new Map();     // instance token -> Camera, for the views of this page

function quantile(values, q) {
  if (!values.length) return null;
  const sorted = [...values].sort((a, b) => a - b);
  const position = (sorted.length - 1) * q, low = Math.floor(position), high = Math.ceil(position);
  return sorted[low] + (sorted[high] - sorted[low]) * (position - low);
}

class Camera {
  constructor(model) {
    this.model = model;
    this.stream = null;
    this.video = null;
    this.sending = null;         // {canvas, context} pairs, made when the camera starts
    this.holding = null;
    this.waiting = null;
    this.timer = null;
    this.asking = false;
    this.inFlight = null;
    this.session = null;
    this.views = new Set();
    this.clear();
  }

  clear() {
    this.sent = 0; this.dropped = 0; this.lost = 0; this.missed = 0; this.latencies = []; this.meshLatencies = [];
    this.stages = {camera: [], wait: [], encode: [], trip: []};   // where capture-to-ack goes (ms), per frame
    this.captures = new Map();   // frame id -> capture time (ms), until its mesh is shown or it is too old
  }

  stats() {
    return {sent: this.sent, dropped: this.dropped, lost: this.lost, missed: this.missed,
            count: this.latencies.length,
            median: quantile(this.latencies, 0.5), p95: quantile(this.latencies, 0.95),
            last: this.latencies.length ? this.latencies[this.latencies.length - 1] : null,
            shown: this.meshLatencies.length, mesh_median: quantile(this.meshLatencies, 0.5),
            mesh_p95: quantile(this.meshLatencies, 0.95),
            stages: Object.fromEntries(Object.entries(this.stages).map(([key, ms]) => [key, quantile(ms, 0.5)]))};
  }

  tell(content, buffers) {
    try { this.model.send(content, undefined, buffers || []); } catch (error) { /* the comm is gone */ }
  }

  sync() {
    if (this.model.get("running")) this.start(); else this.stop("stopped");
  }

  async start() {
    if (this.stream || this.asking) return;
    const media = navigator.mediaDevices;
    if (!media || !media.getUserMedia) {
      this.tell({type: "error", name: "InsecureContext", message: "navigator.mediaDevices is undefined"});
      return;
    }
    const width = this.model.get("width"), height = this.model.get("height"), fps = this.model.get("fps");
    this.asking = true;
    let stream;
    try {
      stream = await media.getUserMedia({audio: false, video: {width: {ideal: width}, height: {ideal: height},
                                                              frameRate: {ideal: fps}}});
    } catch (error) {
      this.asking = false;
      this.tell({type: "error", name: String(error && error.name), message: String(error && error.message)});
      return;
    }
    this.asking = false;
    if (!this.model.get("running")) {            // stopped while the browser asked
      stream.getTracks().forEach(track => track.stop());
      return;
    }
    const video = document.createElement("video");
    video.muted = true; video.playsInline = true; video.srcObject = stream;
    // In the document (but invisible): Chromium presents, and so announces, frames of a video it lays out.
    video.style.cssText = "position:fixed;left:0;top:0;width:2px;height:2px;opacity:0;pointer-events:none";
    document.body.appendChild(video);
    try { await video.play(); } catch (error) { /* a muted video plays; readyState is checked per frame */ }
    this.stream = stream; this.video = video;
    const canvas = () => {
      const element = document.createElement("canvas");
      element.width = width; element.height = height;
      return {canvas: element, context: element.getContext("2d", {willReadFrequently: true})};
    };
    this.sending = canvas();     // the frame being encoded and sent
    this.holding = canvas();     // the newest frame captured while one was in flight
    this.waiting = null;
    this.session = Math.random().toString(36).slice(2) + Date.now().toString(36);
    this.inFlight = null; this.lastOffered = -Infinity; this.next = 0;
    this.clear();
    const track = stream.getVideoTracks()[0];
    const settings = track && track.getSettings ? track.getSettings() : {};
    if (track) track.addEventListener("ended", () => this.stop("ended"));
    this.tell({type: "started", session: this.session, label: track ? track.label : "",
               camera_width: settings.width || null, camera_height: settings.height || null,
               clock: "requestVideoFrameCallback" in video ? "camera frames" : "timer"});
    this.views.forEach(view => view.show(stream));
    if ("requestVideoFrameCallback" in video) {
      let presented = null;
      const onFrame = (now, metadata) => {
        if (this.video !== video) return;
        // Frames the video presented while the page was too busy to call back (counted, never seen).
        if (presented !== null && metadata.presentedFrames > presented + 1) {
          this.missed += metadata.presentedFrames - presented - 1;
        }
        presented = metadata.presentedFrames;
        this.offer(metadata.captureTime || metadata.presentationTime || now);
        video.requestVideoFrameCallback(onFrame);
      };
      video.requestVideoFrameCallback(onFrame);
    } else {
      this.timer = setInterval(() => this.offer(performance.now()), 1000 / Math.max(fps, 1));
    }
  }

  // A new camera frame, captured at `captured` (ms, the page's clock): send it, or hold it if one is in
  // flight (replacing, and dropping, the one held before).
  offer(captured) {
    const video = this.video;
    if (!video || video.readyState < 2) return;   // no frame decoded yet
    // A camera faster than `fps` is thinned to it first (those frames were never asked for);
    // drops are counted on the thinned stream.
    if (captured - this.lastOffered < 1000 / this.model.get("fps") - 2) return;
    this.lastOffered = captured;
    const now = performance.now();
    if (this.inFlight) {
      if (now - this.inFlight.captured < ACK_TIMEOUT_MS) {
        if (this.waiting) this.dropped += 1;
        this.holding.context.drawImage(video, 0, 0, this.holding.canvas.width, this.holding.canvas.height);
        this.waiting = {captured, offered: now};
        return;
      }
      this.lost += 1;                               // never acknowledged: the kernel restarted or lost it
      this.inFlight = null;
    }
    this.waiting = null;
    this.sending.context.drawImage(video, 0, 0, this.sending.canvas.width, this.sending.canvas.height);
    this.send(captured, now);
  }

  // The frame held while the last was in flight goes now that the kernel took that one up.
  sendHeld() {
    const held = this.waiting;
    this.waiting = null;
    [this.sending, this.holding] = [this.holding, this.sending];
    this.send(held.captured, held.offered);
  }

  send(captured, offered) {
    const {canvas, context} = this.sending, width = canvas.width, height = canvas.height;
    const frame = {id: this.next++, captured, offered, started: performance.now(), sentAt: null};
    this.inFlight = frame;
    this.captures.set(frame.id, captured);
    if (this.captures.size > CAPTURES) this.captures.delete(this.captures.keys().next().value);
    const encoding = this.model.get("encoding");
    const content = {type: "frame", session: this.session, id: frame.id, captured: captured / 1000, width, height,
                     encoding, stats: this.stats()};
    if (encoding === "rgba") {
      const pixels = context.getImageData(0, 0, width, height).data;
      this.sent += 1;
      content.stats.sent = this.sent;
      frame.sentAt = performance.now();
      this.tell(content, [pixels.buffer]);
      return;
    }
    canvas.toBlob(blob => {
      if (!blob || this.inFlight !== frame) { if (this.inFlight === frame) this.inFlight = null; return; }
      blob.arrayBuffer().then(buffer => {
        if (this.inFlight !== frame || !this.stream) return;
        this.sent += 1;
        content.stats.sent = this.sent;
        frame.sentAt = performance.now();
        this.tell(content, [buffer]);
      });
    }, "image/jpeg", this.model.get("quality"));
  }

  acknowledge(message) {
    if (message.type === "reset_figures") { this.clear(); return; }   // ids keep counting
    if (message.session !== this.session) return;
    if (message.type === "shown") { this.shown(message.id); return; }
    if (message.type !== "ack") return;
    if (this.inFlight && this.inFlight.id === message.id) {
      const now = performance.now(), frame = this.inFlight;
      this.latencies.push(now - frame.captured);
      if (this.latencies.length > KEEP) this.latencies.shift();
      if (frame.sentAt !== null) {
        const stages = {camera: frame.offered - frame.captured, wait: frame.started - frame.offered,
                        encode: frame.sentAt - frame.started, trip: now - frame.sentAt};
        for (const key in stages) {
          this.stages[key].push(stages[key]);
          if (this.stages[key].length > KEEP) this.stages[key].shift();
        }
      }
      this.inFlight = null;
      if (this.waiting && this.stream) this.sendHeld();
    }
  }

  // The kernel says the mesh made from frame `id` reached the page: its latency from capture.
  shown(id) {
    const captured = this.captures.get(id);
    if (captured === undefined) return;
    this.meshLatencies.push(performance.now() - captured);
    if (this.meshLatencies.length > KEEP) this.meshLatencies.shift();
    for (const key of [...this.captures.keys()]) if (key <= id) this.captures.delete(key);  // older ones never will be
  }

  stop(reason) {
    const had = this.stream !== null;
    if (this.timer !== null) { clearInterval(this.timer); this.timer = null; }
    if (this.stream) this.stream.getTracks().forEach(track => track.stop());
    if (this.video) this.video.remove();
    this.stream = null; this.video = null; this.inFlight = null; this.waiting = null;
    this.views.forEach(view => view.show(null));
    if (had || reason === "closed") this.tell({type: "stopped", reason, session: this.session, stats: this.stats()});
  }
}

function initialize({ model }) {
  const camera = new Camera(model);
  const token = model.get("_instance");
  cameras.set(token, camera);
  const onRunning = () => camera.sync();
  const onMessage = message => camera.acknowledge(message);
  const onHide = () => camera.stop("closed");
  model.on("change:running", onRunning);
  model.on("msg:custom", onMessage);
  // Before the front end's own unload handlers (capture runs first): Voila's close the kernel's
  // connection there, and a message sent on pagehide never reaches the kernel.
  window.addEventListener("beforeunload", onHide, {capture: true});
  window.addEventListener("pagehide", onHide);
  if (model.get("running")) camera.start();
  return () => {
    window.removeEventListener("beforeunload", onHide, {capture: true});
    window.removeEventListener("pagehide", onHide);
    camera.stop("closed");
    cameras.delete(token);
  };
}

function render({ model, el }) {
  el.classList.add("sketchrig-webcam");
  const video = document.createElement("video");
  video.muted = true; video.playsInline = true; video.autoplay = true;
  video.style.cssText = "display:block;background:#222;transform:scaleX(-1)";
  video.width = model.get("preview_width");
  const status = document.createElement("div");
  status.className = "sketchrig-webcam-status";
  status.style.cssText = "font-size:12px;color:#444;max-width:" + model.get("preview_width") + "px";
  el.append(video, status);
  const showStatus = () => { status.textContent = model.get("status"); };
  model.on("change:status", showStatus);
  showStatus();
  const view = {show(stream) { video.srcObject = stream; video.style.visibility = stream ? "visible" : "hidden"; }};
  const camera = cameras.get(model.get("_instance"));
  if (camera) { camera.views.add(view); view.show(camera.stream); }
  return () => {
    model.off("change:status", showStatus);
    if (camera) camera.views.delete(view);
  };
}

export default { initialize, render };
"""
