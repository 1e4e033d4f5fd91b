// Canvas drawing: the fitted skeleton (front view) and the angle charts (live angles of the
// current repetition against the template's mean and tolerance band, on the template's
// time axis, i.e. the repetition progress reported by the server).

export function drawSkeleton(canvas, joints, parents, tracked) {
  const ctx = canvas.getContext('2d');
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.fillStyle = '#10151c';
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const visible = joints.filter((p) => p);
  if (visible.length === 0) return;
  // Front view (x right, y up), centred on the visible joints, 1 m = 40% of the height.
  const cx = visible.reduce((s, p) => s + p[0], 0) / visible.length;
  const cy = visible.reduce((s, p) => s + p[1], 0) / visible.length;
  const scale = canvas.height * 0.4;
  const toScreen = (p) => [canvas.width / 2 + (p[0] - cx) * scale, canvas.height / 2 - (p[1] - cy) * scale];
  ctx.lineWidth = 4;
  ctx.strokeStyle = tracked ? '#4fc3f7' : '#78909c';
  for (let j = 0; j < joints.length; j += 1) {
    const parent = parents[j];
    if (parent < 0 || !joints[j] || !joints[parent]) continue;
    const [x0, y0] = toScreen(joints[parent]);
    const [x1, y1] = toScreen(joints[j]);
    ctx.beginPath();
    ctx.moveTo(x0, y0);
    ctx.lineTo(x1, y1);
    ctx.stroke();
  }
  ctx.fillStyle = '#ffffff';
  for (const p of visible) {
    const [x, y] = toScreen(p);
    ctx.beginPath();
    ctx.arc(x, y, 3, 0, 2 * Math.PI);
    ctx.fill();
  }
}

export class AngleChart {
  // `curve`: {name, mean_deg: [...], band_deg: [...]} of the template, one value per
  // template frame.
  constructor(container, curve) {
    this.curve = curve;
    this.wrapper = document.createElement('figure');
    this.wrapper.className = 'chart';
    this.canvas = document.createElement('canvas');
    this.canvas.width = 320;
    this.canvas.height = 130;
    const caption = document.createElement('figcaption');
    caption.textContent = curve.name.replaceAll('_', ' ');
    this.value = document.createElement('span');
    this.value.className = 'angle-value';
    caption.append(' ', this.value);
    this.wrapper.append(this.canvas, caption);
    container.append(this.wrapper);
    const lows = curve.mean_deg.map((m, i) => m - curve.band_deg[i]);
    const highs = curve.mean_deg.map((m, i) => m + curve.band_deg[i]);
    this.min = Math.min(...lows) - 15;
    this.max = Math.max(...highs) + 15;
    this.trace = [];
    this.previous = [];
    this.draw();
  }

  push(progress, degrees) {
    this.value.textContent = Number.isFinite(degrees) ? `${degrees.toFixed(1)}°` : '–';
    if (progress === null || !Number.isFinite(degrees)) return;
    this.min = Math.min(this.min, degrees - 5);
    this.max = Math.max(this.max, degrees + 5);
    this.trace.push([progress, degrees]);
    if (this.trace.length > 2000) this.trace.shift();
  }

  endRepetition() {
    this.previous = this.trace;
    this.trace = [];
  }

  draw() {
    const { canvas, curve } = this;
    const ctx = canvas.getContext('2d');
    const w = canvas.width;
    const h = canvas.height;
    const n = curve.mean_deg.length;
    const x = (p) => p * (w - 1);
    const y = (deg) => h - ((deg - this.min) / (this.max - this.min)) * h;
    ctx.clearRect(0, 0, w, h);
    ctx.fillStyle = '#f4f6f8';
    ctx.fillRect(0, 0, w, h);
    // Tolerance band, then the template's mean.
    ctx.beginPath();
    for (let i = 0; i < n; i += 1) ctx.lineTo(x(i / (n - 1)), y(curve.mean_deg[i] + curve.band_deg[i]));
    for (let i = n - 1; i >= 0; i -= 1) ctx.lineTo(x(i / (n - 1)), y(curve.mean_deg[i] - curve.band_deg[i]));
    ctx.closePath();
    ctx.fillStyle = 'rgba(76, 175, 80, 0.25)';
    ctx.fill();
    ctx.beginPath();
    for (let i = 0; i < n; i += 1) ctx.lineTo(x(i / (n - 1)), y(curve.mean_deg[i]));
    ctx.strokeStyle = '#2e7d32';
    ctx.lineWidth = 1.5;
    ctx.stroke();
    const plot = (points, colour) => {
      ctx.fillStyle = colour;
      for (const [p, deg] of points) ctx.fillRect(x(p) - 1.5, y(deg) - 1.5, 3, 3);
    };
    plot(this.previous, '#b0bec5');
    plot(this.trace, '#d84315');
  }
}
