// Recorded motions in kinemo's native formats (docs/FORMATS.md), parsed in the browser for
// replay: native JSON ({"format": "kinemo-motion", "layout", "frames": [{"t", "joints"}]})
// and native CSV (frame,time_s,<joint>_x,<joint>_y,<joint>_z[,<joint>_c]).

// Returns {layoutId, jointNames, frames: [{t, joints: [[x, y, z, c], ...]}]}.
// `layouts` is the server's GET /api/v1/layouts list (CSV files name joints, not layouts).
export function parseRecording(name, text, layouts) {
  const trimmed = text.trimStart();
  if (trimmed.startsWith('{')) return parseNativeJson(name, trimmed);
  return parseNativeCsv(name, text, layouts);
}

function parseNativeJson(name, text) {
  let doc;
  try {
    doc = JSON.parse(text);
  } catch (e) {
    throw new Error(`${name}: not valid JSON (${e.message})`);
  }
  if (!doc.layout || !Array.isArray(doc.frames)) {
    throw new Error(`${name}: expected a kinemo-motion document with "layout" and "frames"`);
  }
  const frames = doc.frames.map((f, i) => {
    if (typeof f.t !== 'number' || !Array.isArray(f.joints)) {
      throw new Error(`${name}: frames[${i}]: expected {"t": seconds, "joints": [...]}`);
    }
    return { t: f.t, joints: f.joints };
  });
  return { layoutId: doc.layout.id, jointNames: doc.layout.joints || [], frames };
}

function parseNativeCsv(name, text, layouts) {
  const lines = text.split(/\r\n|\n|\r/).filter((l) => l.trim() !== '' && !l.startsWith('#'));
  if (lines.length < 2) throw new Error(`${name}: expected a header and at least one frame`);
  const header = lines[0].split(',').map((s) => s.trim());
  if (header[0] !== 'frame' || header[1] !== 'time_s') {
    throw new Error(`${name}:1: expected a native CSV header "frame,time_s,<joint>_x,..."`);
  }
  const columns = header.slice(2);
  const perJoint = columns.length > 3 && columns[3].endsWith('_c') ? 4 : 3;
  if (columns.length % perJoint !== 0) throw new Error(`${name}:1: ragged joint columns`);
  const jointNames = [];
  for (let i = 0; i < columns.length; i += perJoint) jointNames.push(columns[i].replace(/_x$/, ''));
  const lower = jointNames.map((n) => n.toLowerCase());
  const layout = layouts.find((l) => l.joints.length === lower.length &&
    l.joints.every((n, i) => n.toLowerCase() === lower[i]));
  if (!layout) throw new Error(`${name}: its joints match no layout the server knows`);
  const frames = [];
  for (let li = 1; li < lines.length; li += 1) {
    const fields = lines[li].split(',');
    if (fields.length !== header.length) {
      throw new Error(`${name}:${li + 1}: ${fields.length} fields, header has ${header.length}`);
    }
    const t = Number(fields[1]);
    const joints = [];
    for (let j = 0; j < jointNames.length; j += 1) {
      const base = 2 + j * perJoint;
      const xyz = [0, 1, 2].map((k) => (fields[base + k].trim() === '' ? NaN : Number(fields[base + k])));
      const c = perJoint === 4 ? Number(fields[base + 3]) : 1;
      joints.push(xyz.some((v) => !Number.isFinite(v)) || c === 0 ? null : [...xyz, c]);
    }
    frames.push({ t, joints });
  }
  return { layoutId: layout.id, jointNames, frames };
}

// Plays several recordings back to back as one continuous stream: each file's times are
// shifted to start one frame interval after the previous file's end.
export function concatenate(recordings) {
  if (recordings.length === 0) throw new Error('no recording chosen');
  const layoutId = recordings[0].layoutId;
  const frames = [];
  let offset = 0;
  for (const r of recordings) {
    if (r.layoutId !== layoutId) {
      throw new Error(`recordings mix layouts ${layoutId} and ${r.layoutId}`);
    }
    if (r.frames.length === 0) continue;
    const t0 = r.frames[0].t;
    const dt = r.frames.length > 1 ? (r.frames[r.frames.length - 1].t - t0) / (r.frames.length - 1) : 1 / 30;
    for (const f of r.frames) frames.push({ t: offset + (f.t - t0), joints: f.joints });
    offset = frames[frames.length - 1].t + dt;
  }
  return { layoutId, jointNames: recordings[0].jointNames, frames };
}
