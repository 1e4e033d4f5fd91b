// The webcam source: MediaPipe Pose (legacy solution API, npm @mediapipe/pose) running in
// the page on the camera video. Its script, WebAssembly and model files are served from
// /mediapipe/ (copied there by the build), so nothing is downloaded at run time.
//
// MediaPipe's world landmarks are metres around the hip centre, x to the image's right,
// y down, z growing away from the camera (a right-handed frame); kinemo's convention is
// right-handed with +Y up (docs/CONVENTIONS.md), so y and z are negated (a rotation of
// 180 degrees about x, which keeps the handedness). Visibility becomes the confidence.

let loading = null;

function loadPoseScript() {
  if (window.Pose) return Promise.resolve();
  if (!loading) {
    loading = new Promise((resolve, reject) => {
      const script = document.createElement('script');
      script.src = '/mediapipe/pose.js';
      script.crossOrigin = 'anonymous';
      script.onload = () => (window.Pose ? resolve() : reject(new Error('pose.js loaded without Pose')));
      script.onerror = () => reject(new Error('cannot load /mediapipe/pose.js (was the web app built?)'));
      document.head.append(script);
    });
  }
  return loading;
}

export function toKinemoJoints(worldLandmarks) {
  return worldLandmarks.map((l) => {
    const c = Math.max(0, Math.min(1, l.visibility ?? 1));
    return c === 0 ? null : [l.x, -l.y, -l.z, c];
  });
}

// Runs the camera until stop() is called; onFrame({t, joints}) for every video frame in
// which a pose was found, onStatus(text) for progress.
export class CameraSource {
  constructor(video, { modelComplexity = 1, onFrame, onStatus }) {
    this.video = video;
    this.modelComplexity = modelComplexity;
    this.onFrame = onFrame;
    this.onStatus = onStatus;
    this.running = false;
  }

  async start() {
    this.onStatus('loading MediaPipe Pose…');
    await loadPoseScript();
    this.pose = new window.Pose({ locateFile: (file) => `/mediapipe/${file}` });
    this.pose.setOptions({
      modelComplexity: this.modelComplexity,
      smoothLandmarks: true,
      enableSegmentation: false,
      minDetectionConfidence: 0.5,
      minTrackingConfidence: 0.5,
    });
    this.pose.onResults((results) => this.handle(results));
    this.onStatus('opening the camera…');
    this.stream = await navigator.mediaDevices.getUserMedia({ video: { width: 640, height: 480 }, audio: false });
    this.video.srcObject = this.stream;
    this.video.hidden = false;
    await this.video.play();
    await this.pose.initialize();
    this.onStatus('camera running');
    this.running = true;
    this.t0 = performance.now();
    this.videoFrames = 0;
    this.poseFrames = 0;
    this.loop();
  }

  async loop() {
    while (this.running) {
      if (this.video.readyState >= 2) {
        this.captureTime = (performance.now() - this.t0) / 1000;
        try {
          await this.pose.send({ image: this.video });
          this.videoFrames += 1;
        } catch (e) {
          this.onStatus(`pose estimation failed: ${e.message}`);
          this.running = false;
          break;
        }
      }
      await new Promise((r) => requestAnimationFrame(r));
    }
  }

  handle(results) {
    if (!this.running || !results.poseWorldLandmarks) return;
    this.poseFrames += 1;
    this.onFrame({ t: this.captureTime, joints: toKinemoJoints(results.poseWorldLandmarks) });
  }

  async stop() {
    this.running = false;
    if (this.stream) for (const track of this.stream.getTracks()) track.stop();
    this.video.hidden = true;
    if (this.pose) await this.pose.close();
  }
}
