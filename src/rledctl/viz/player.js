/* rledctl animation player: plain WebGL, no third-party code, no network.
 *
 * The data (JSON in #rled-data) holds triangle meshes per body (positions quantised to
 * uint16 over their box, normals int8) and, per display frame, every body's placement
 * (position + quaternion x, y, z, w, computed by Pinocchio in Python) for the measured q
 * and for the desired q_d (the ghost). The page does no kinematics: it draws each body at
 * its placement, blending the two frames around the current time.
 *
 * window.rledAnim exposes the state for scripts and tests: setTime(t), play(), pause(),
 * setVisible(arm, ghost), state() → {t, playing, speed, renderedT, frames, t0, t1, gl, bodies}.
 */
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("rled-data").textContent);

  // ------------------------------------------------------------------ decoding
  function bytes(s) {
    var bin = atob(s), n = bin.length, u = new Uint8Array(n);
    for (var i = 0; i < n; i++) u[i] = bin.charCodeAt(i);
    return u.buffer;
  }
  var times = new Float64Array(bytes(D.times));
  var poses = new Float32Array(bytes(D.poses));
  var ghost = new Float32Array(bytes(D.ghost));
  var qAct = new Float32Array(bytes(D.q));
  var qDes = new Float32Array(bytes(D.q_des));
  var NF = D.n_frames, NB = D.n_bodies, NJ = D.joints.length;
  var t0 = D.t0, t1 = D.t1;

  // ------------------------------------------------------------------ matrices (column-major)
  function mul(a, b) {
    var o = new Float32Array(16);
    for (var c = 0; c < 4; c++)
      for (var r = 0; r < 4; r++) {
        var s = 0;
        for (var k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
        o[c * 4 + r] = s;
      }
    return o;
  }
  function perspective(fovy, aspect, near, far) {
    var f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far), o = new Float32Array(16);
    o[0] = f / aspect; o[5] = f; o[10] = (far + near) * nf; o[11] = -1; o[14] = 2 * far * near * nf;
    return o;
  }
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function norm(a) { var l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function lookAt(eye, target, up) {
    var z = norm(sub(eye, target)), x = norm(cross(up, z)), y = cross(z, x), o = new Float32Array(16);
    o[0] = x[0]; o[4] = x[1]; o[8] = x[2]; o[12] = -dot(x, eye);
    o[1] = y[0]; o[5] = y[1]; o[9] = y[2]; o[13] = -dot(y, eye);
    o[2] = z[0]; o[6] = z[1]; o[10] = z[2]; o[14] = -dot(z, eye);
    o[15] = 1;
    return o;
  }
  function poseMatrix(P, base, P2, base2, w, out) {
    // blend two placements: lerp of positions, normalised lerp of quaternions
    var x = P[base + 3], y = P[base + 4], z = P[base + 5], qw = P[base + 6];
    var px = P[base], py = P[base + 1], pz = P[base + 2];
    if (w > 0) {
      var x2 = P2[base2 + 3], y2 = P2[base2 + 4], z2 = P2[base2 + 5], w2 = P2[base2 + 6];
      if (x * x2 + y * y2 + z * z2 + qw * w2 < 0) { x2 = -x2; y2 = -y2; z2 = -z2; w2 = -w2; }
      x += w * (x2 - x); y += w * (y2 - y); z += w * (z2 - z); qw += w * (w2 - qw);
      var l = Math.hypot(x, y, z, qw) || 1; x /= l; y /= l; z /= l; qw /= l;
      px += w * (P2[base2] - px); py += w * (P2[base2 + 1] - py); pz += w * (P2[base2 + 2] - pz);
    }
    out[0] = 1 - 2 * (y * y + z * z); out[1] = 2 * (x * y + z * qw); out[2] = 2 * (x * z - y * qw); out[3] = 0;
    out[4] = 2 * (x * y - z * qw); out[5] = 1 - 2 * (x * x + z * z); out[6] = 2 * (y * z + x * qw); out[7] = 0;
    out[8] = 2 * (x * z + y * qw); out[9] = 2 * (y * z - x * qw); out[10] = 1 - 2 * (x * x + y * y); out[11] = 0;
    out[12] = px; out[13] = py; out[14] = pz; out[15] = 1;
    return out;
  }

  // ------------------------------------------------------------------ time
  function frameAt(t) {
    // index k and weight w with times[k] <= t < times[k+1]
    if (t <= times[0]) return [0, 0];
    if (t >= times[NF - 1]) return [NF - 1, 0];
    var lo = 0, hi = NF - 1;
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (times[mid] <= t) lo = mid; else hi = mid; }
    var span = times[hi] - times[lo];
    return [lo, span > 0 ? (t - times[lo]) / span : 0];
  }
  function jointValues(arr, k, w) {
    var out = new Array(NJ), k2 = Math.min(k + 1, NF - 1);
    for (var j = 0; j < NJ; j++) out[j] = arr[k * NJ + j] + w * (arr[k2 * NJ + j] - arr[k * NJ + j]);
    return out;
  }

  // ------------------------------------------------------------------ state and UI
  var state = { t: t0, playing: false, speed: D.speed || 1, loop: true, arm: true, ghost: true, renderedT: NaN,
                renders: 0 };
  var $ = function (id) { return document.getElementById(id); };
  var slider = $("slider"), playBtn = $("play"), timeLbl = $("time"), banner = $("banner");
  var span = t1 - t0;
  slider.min = String(t0); slider.max = String(t1);
  slider.step = NF > 1 ? String(span / (NF - 1)) : "any";
  slider.value = String(t0);

  $("title").textContent = D.title;
  var meta = $("meta");
  var statusTxt = document.createElement("span");
  statusTxt.textContent = "status " + D.status;
  if (D.status !== "ok") statusTxt.className = "bad";
  meta.appendChild(statusTxt);
  meta.appendChild(document.createTextNode(
    " · " + D.geometry + " (" + D.triangles + " triangles) · " + NF + " frames" +
    (D.run_id ? " · run " + D.run_id : "") +
    (D.notes.length ? " · " + D.notes.join("; ") : "")));
  var sel = $("speed"), best = 0;
  for (var i = 0; i < sel.options.length; i++)
    if (Math.abs(Math.log(sel.options[i].value / state.speed)) < Math.abs(Math.log(sel.options[best].value / state.speed))) best = i;
  sel.selectedIndex = best; state.speed = parseFloat(sel.options[best].value);

  var tbody = $("joints").tBodies[0], cells = [];
  var scaleErr = D.units.map(function (u) { return u === "m" ? 1000 : 1000; });
  var errUnit = D.units.map(function (u) { return u === "m" ? "mm" : "mrad"; });
  for (var j = 0; j < NJ; j++) {
    var tr = document.createElement("tr"), row = [];
    for (var c = 0; c < 4; c++) { var td = document.createElement("td"); tr.appendChild(td); row.push(td); }
    row[0].textContent = D.joints[j];
    tbody.appendChild(tr); cells.push(row);
  }
  function fmt(x, digits) { return (x >= 0 ? " " : "") + x.toFixed(digits); }
  function sig(x) {
    var a = Math.abs(x);
    if (a === 0) return " 0";
    if (a >= 100) return fmt(x, 0);
    if (a >= 1) return fmt(x, 2);
    if (a >= 0.01) return fmt(x, 3);
    return (x >= 0 ? " " : "") + x.toExponential(2);
  }
  if (D.divergence) {
    $("divmark").hidden = false;
    banner.hidden = false;
    banner.textContent = "DIVERGED at t = " + D.divergence.t.toFixed(4) + " s" +
      (D.divergence.cause ? ": " + D.divergence.cause : "") + " — animated up to there";
  }

  function updateText() {
    var f = frameAt(state.t), q = jointValues(qAct, f[0], f[1]), qd = jointValues(qDes, f[0], f[1]);
    var worst = 0, worstJ = 0;
    for (var j = 0; j < NJ; j++) {
      var e = q[j] - qd[j];
      cells[j][1].textContent = fmt(q[j], 4) + " " + D.units[j];
      cells[j][2].textContent = fmt(qd[j], 4);
      cells[j][3].textContent = sig(e * scaleErr[j]) + " " + errUnit[j];
      if (Math.abs(e) > worst) { worst = Math.abs(e); worstJ = j; }
    }
    $("errnow").textContent = "max |q̃| = " + sig(worst * scaleErr[worstJ]).trim() + " " + errUnit[worstJ] +
      " (" + D.joints[worstJ] + ")";
    timeLbl.textContent = "t = " + state.t.toFixed(3) + " / " + t1.toFixed(3) + " s";
    if (D.divergence) banner.className = state.t >= t1 - 1e-9 ? "strong" : "";
  }

  // the error sparkline under the slider: log10 max_j |q̃_j| over the run
  var spark = $("spark"), sparkData = null;
  function drawSpark() {
    var w = spark.clientWidth, h = spark.clientHeight, dpr = window.devicePixelRatio || 1;
    if (!w || !h) return;
    spark.width = Math.round(w * dpr); spark.height = Math.round(h * dpr);
    var g = spark.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    if (!sparkData) {
      sparkData = new Float64Array(NF);
      for (var k = 0; k < NF; k++) {
        var m = 0;
        for (var j = 0; j < NJ; j++) m = Math.max(m, Math.abs(qAct[k * NJ + j] - qDes[k * NJ + j]));
        sparkData[k] = Math.log10(Math.max(m, 1e-12));
      }
    }
    var lo = Infinity, hi = -Infinity;
    for (var k2 = 0; k2 < NF; k2++) { lo = Math.min(lo, sparkData[k2]); hi = Math.max(hi, sparkData[k2]); }
    if (hi - lo < 1e-9) { hi = lo + 1; }
    g.strokeStyle = "#f0b44c"; g.lineWidth = 1; g.beginPath();
    for (var k3 = 0; k3 < NF; k3++) {
      var x = span > 0 ? (times[k3] - t0) / span * w : 0, y = h - 1 - (sparkData[k3] - lo) / (hi - lo) * (h - 2);
      if (k3 === 0) g.moveTo(x, y); else g.lineTo(x, y);
    }
    g.stroke();
    var xc = span > 0 ? (state.t - t0) / span * w : 0;
    g.fillStyle = "#ffffff"; g.fillRect(Math.round(xc) - 1, 0, 2, h);
  }

  // ------------------------------------------------------------------ WebGL
  var canvas = $("gl");
  var gl = null;
  try {
    var attrs = { antialias: true, preserveDrawingBuffer: true };
    gl = canvas.getContext("webgl", attrs) || canvas.getContext("experimental-webgl", attrs);
  } catch (e) { gl = null; }
  var bodies = [], lineBufs = [], prog = null, lprog = null;
  if (!gl) { $("nogl").hidden = false; }

  function shader(type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  function program(vs, fs) {
    var p = gl.createProgram();
    gl.attachShader(p, shader(gl.VERTEX_SHADER, vs)); gl.attachShader(p, shader(gl.FRAGMENT_SHADER, fs));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    return p;
  }
  var precision = "#ifdef GL_FRAGMENT_PRECISION_HIGH\nprecision highp float;\n#else\nprecision mediump float;\n#endif\n";
  var VS = [
    "attribute vec3 aPos; attribute vec3 aNrm;",
    "uniform mat4 uModel; uniform mat4 uViewProj; uniform vec3 uLo; uniform vec3 uSpan;",
    "varying vec3 vN; varying vec3 vW;",
    "void main() {",
    "  vec4 w = uModel * vec4(uLo + aPos * uSpan, 1.0);",
    "  vW = w.xyz; vN = (uModel * vec4(aNrm, 0.0)).xyz;",
    "  gl_Position = uViewProj * w;",
    "}"].join("\n");
  var FS = precision + [
    "uniform vec4 uColor; uniform vec3 uEye;",
    "varying vec3 vN; varying vec3 vW;",
    "void main() {",
    "  vec3 n = normalize(vN); vec3 v = normalize(uEye - vW);",
    "  if (dot(n, v) < 0.0) n = -n;",
    "  vec3 sky = normalize(vec3(0.35, 0.25, 1.0));",
    "  float d = 0.30 + 0.50 * max(dot(n, v), 0.0) + 0.30 * max(dot(n, sky), 0.0);",
    "  float s = pow(max(dot(n, normalize(v + sky)), 0.0), 48.0) * 0.25;",
    "  gl_FragColor = vec4(min(uColor.rgb * d + s, vec3(1.0)), uColor.a);",
    "}"].join("\n");
  var LVS = "attribute vec3 aPos; uniform mat4 uViewProj; void main() { gl_Position = uViewProj * vec4(aPos, 1.0); }";
  var LFS = precision + "uniform vec4 uColor; void main() { gl_FragColor = uColor; }";

  function setupGL() {
    prog = program(VS, FS); lprog = program(LVS, LFS);
    prog.aPos = gl.getAttribLocation(prog, "aPos"); prog.aNrm = gl.getAttribLocation(prog, "aNrm");
    ["uModel", "uViewProj", "uLo", "uSpan", "uColor", "uEye"].forEach(function (u) { prog[u] = gl.getUniformLocation(prog, u); });
    lprog.aPos = gl.getAttribLocation(lprog, "aPos");
    lprog.uViewProj = gl.getUniformLocation(lprog, "uViewProj"); lprog.uColor = gl.getUniformLocation(lprog, "uColor");
    var u32 = gl.getExtension("OES_element_index_uint");
    D.bodies.forEach(function (b) {
      var parts = [];
      b.parts.forEach(function (p) {
        if (p.index32 && !u32) return;
        var vb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, vb);
        gl.bufferData(gl.ARRAY_BUFFER, new Uint16Array(bytes(p.vertices)), gl.STATIC_DRAW);
        var nb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, nb);
        gl.bufferData(gl.ARRAY_BUFFER, new Int8Array(bytes(p.normals)), gl.STATIC_DRAW);
        var idx = p.index32 ? new Uint32Array(bytes(p.indices)) : new Uint16Array(bytes(p.indices));
        var ib = gl.createBuffer(); gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
        gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, idx, gl.STATIC_DRAW);
        parts.push({ vb: vb, nb: nb, ib: ib, count: idx.length, type: p.index32 ? gl.UNSIGNED_INT : gl.UNSIGNED_SHORT,
                     lo: p.lo, span: p.span, color: p.color });
      });
      bodies.push({ name: b.name, kind: b.kind, parts: parts });
    });
    // the floor grid under the arm's extent and the world axes at the origin
    var lo = D.bounds[0], hi = D.bounds[1];
    var size = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 0.2);
    var step = Math.pow(10, Math.floor(Math.log10(size / 2)));
    if (size / step > 16) step *= 5; else if (size / step > 8) step *= 2;
    var cx = Math.round((lo[0] + hi[0]) / 2 / step) * step, cy = Math.round((lo[1] + hi[1]) / 2 / step) * step;
    var half = Math.ceil(0.75 * size / step) * step, z = Math.min(lo[2], 0) - 1e-3;
    var g = [];
    for (var a = -half; a <= half + 1e-9; a += step) {
      g.push(cx + a, cy - half, z, cx + a, cy + half, z, cx - half, cy + a, z, cx + half, cy + a, z);
    }
    addLines(g, [0.42, 0.46, 0.52, 1]);
    var L = 0.15 * size;
    addLines([0, 0, z, L, 0, z], [0.9, 0.3, 0.3, 1]);
    addLines([0, 0, z, 0, L, z], [0.3, 0.8, 0.35, 1]);
    addLines([0, 0, z, 0, 0, z + L], [0.35, 0.55, 1.0, 1]);
  }
  function addLines(arr, color) {
    var b = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, b);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(arr), gl.STATIC_DRAW);
    lineBufs.push({ buf: b, count: arr.length / 3, color: color });
  }

  // ------------------------------------------------------------------ camera
  var cam = {};
  function resetCamera() {
    var lo = D.bounds[0], hi = D.bounds[1];
    cam.target = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
    var diag = Math.max(Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]), 0.1);
    cam.dist = 0.95 * diag / (2 * Math.tan(20 * Math.PI / 180));
    cam.az = -65 * Math.PI / 180; cam.el = 18 * Math.PI / 180;
    dirty = true;
  }
  function eye() {
    var c = Math.cos(cam.el);
    return [cam.target[0] + cam.dist * c * Math.cos(cam.az), cam.target[1] + cam.dist * c * Math.sin(cam.az),
            cam.target[2] + cam.dist * Math.sin(cam.el)];
  }

  // ------------------------------------------------------------------ drawing
  var dirty = true, model = new Float32Array(16);
  var GHOST = [0.35, 0.85, 1.0, 0.30];
  function resize() {
    var dpr = window.devicePixelRatio || 1;
    var w = Math.max(1, Math.round(canvas.clientWidth * dpr)), h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; dirty = true; }
  }
  function drawBodies(P, k, w, ghostPass) {
    var k2 = Math.min(k + 1, NF - 1);
    gl.useProgram(prog);
    gl.enableVertexAttribArray(prog.aPos); gl.enableVertexAttribArray(prog.aNrm);
    for (var b = 0; b < bodies.length; b++) {
      // a ghost body where the arm is (within 0.1 mm, 1e-4 rad) would be hidden: skip it
      if (ghostPass && coincide(k, b) && coincide(k2, b)) continue;
      poseMatrix(P, (k * NB + b) * 7, P, (k2 * NB + b) * 7, w, model);
      gl.uniformMatrix4fv(prog.uModel, false, model);
      var parts = bodies[b].parts;
      for (var i = 0; i < parts.length; i++) {
        var p = parts[i];
        gl.uniform3fv(prog.uLo, p.lo); gl.uniform3fv(prog.uSpan, p.span);
        gl.uniform4fv(prog.uColor, ghostPass ? GHOST : p.color);
        gl.bindBuffer(gl.ARRAY_BUFFER, p.vb); gl.vertexAttribPointer(prog.aPos, 3, gl.UNSIGNED_SHORT, true, 0, 0);
        gl.bindBuffer(gl.ARRAY_BUFFER, p.nb); gl.vertexAttribPointer(prog.aNrm, 3, gl.BYTE, true, 0, 0);
        gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, p.ib);
        gl.drawElements(gl.TRIANGLES, p.count, p.type, 0);
      }
    }
  }
  function coincide(k, b) {
    var i = (k * NB + b) * 7, dp = 0, same = 0, flip = 0;
    for (var c = 0; c < 3; c++) dp = Math.max(dp, Math.abs(poses[i + c] - ghost[i + c]));
    for (var c2 = 3; c2 < 7; c2++) {
      same = Math.max(same, Math.abs(poses[i + c2] - ghost[i + c2]));
      flip = Math.max(flip, Math.abs(poses[i + c2] + ghost[i + c2]));
    }
    return dp < 1e-4 && Math.min(same, flip) < 5e-5;
  }
  function render() {
    resize();
    if (!gl) { state.renderedT = state.t; return; }
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.122, 0.137, 0.165, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST); gl.depthFunc(gl.LEQUAL);
    var e = eye();
    var proj = perspective(40 * Math.PI / 180, canvas.width / canvas.height, cam.dist / 200, cam.dist * 50);
    // on a wide view, centre the arm in the part that the text panel leaves free
    var shift = canvas.clientWidth > 640 ? 0.22 : 0;
    proj[8] -= shift;
    var vp = mul(proj, lookAt(e, cam.target, [0, 0, 1]));
    // grid and axes
    gl.useProgram(lprog);
    gl.uniformMatrix4fv(lprog.uViewProj, false, vp);
    gl.enableVertexAttribArray(lprog.aPos);
    lineBufs.forEach(function (l) {
      gl.uniform4fv(lprog.uColor, l.color);
      gl.bindBuffer(gl.ARRAY_BUFFER, l.buf); gl.vertexAttribPointer(lprog.aPos, 3, gl.FLOAT, false, 0, 0);
      gl.drawArrays(gl.LINES, 0, l.count);
    });
    gl.disableVertexAttribArray(lprog.aPos);
    var f = frameAt(state.t);
    gl.useProgram(prog);
    gl.uniformMatrix4fv(prog.uViewProj, false, vp);
    gl.uniform3fv(prog.uEye, e);
    gl.disable(gl.BLEND); gl.depthMask(true);
    if (state.arm) drawBodies(poses, f[0], f[1], false);
    if (state.ghost) {
      // where the arm tracks, the ghost coincides with it and is hidden (pushed back)
      gl.enable(gl.BLEND); gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA); gl.depthMask(false);
      gl.enable(gl.POLYGON_OFFSET_FILL); gl.polygonOffset(2, 4);
      drawBodies(ghost, f[0], f[1], true);
      gl.disable(gl.POLYGON_OFFSET_FILL); gl.depthMask(true); gl.disable(gl.BLEND);
    }
    gl.disableVertexAttribArray(prog.aPos); gl.disableVertexAttribArray(prog.aNrm);
    state.renderedT = state.t;
    state.renders += 1;
  }

  // ------------------------------------------------------------------ interaction
  function setTime(t) {
    state.t = Math.min(Math.max(t, t0), t1);
    slider.value = String(state.t);
    updateText(); drawSpark(); dirty = true;
  }
  function setPlaying(on) {
    if (on && state.t >= t1 - 1e-9) state.t = t0;
    state.playing = on; last = null;
    playBtn.textContent = on ? "❚❚" : "▶";
  }
  playBtn.addEventListener("click", function () { setPlaying(!state.playing); });
  slider.addEventListener("input", function () { setPlaying(false); setTime(parseFloat(slider.value)); });
  sel.addEventListener("change", function () { state.speed = parseFloat(sel.value); });
  $("loop").addEventListener("change", function (ev) { state.loop = ev.target.checked; });
  $("showghost").addEventListener("change", function (ev) { state.ghost = ev.target.checked; dirty = true; });
  document.addEventListener("keydown", function (ev) {
    if (ev.target && ev.target.tagName === "SELECT") return;
    var stepT = NF > 1 ? span / (NF - 1) : 0;
    if (ev.key === " ") { setPlaying(!state.playing); ev.preventDefault(); }
    else if (ev.target === slider) return;
    else if (ev.key === "ArrowRight") { setPlaying(false); setTime(state.t + stepT); ev.preventDefault(); }
    else if (ev.key === "ArrowLeft") { setPlaying(false); setTime(state.t - stepT); ev.preventDefault(); }
    else if (ev.key === "Home") { setPlaying(false); setTime(t0); }
    else if (ev.key === "End") { setPlaying(false); setTime(t1); }
  });
  var drag = null;
  canvas.addEventListener("contextmenu", function (ev) { ev.preventDefault(); });
  canvas.addEventListener("pointerdown", function (ev) {
    drag = { x: ev.clientX, y: ev.clientY, pan: ev.button === 2 || ev.shiftKey };
    canvas.setPointerCapture(ev.pointerId); canvas.style.cursor = "grabbing";
  });
  canvas.addEventListener("pointermove", function (ev) {
    if (!drag) return;
    var dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
    drag.x = ev.clientX; drag.y = ev.clientY;
    if (drag.pan) {
      var e = eye(), fwd = norm(sub(cam.target, e)), right = norm(cross(fwd, [0, 0, 1])), up = cross(right, fwd);
      var s = cam.dist * 2 * Math.tan(20 * Math.PI / 180) / Math.max(canvas.clientHeight, 1);
      for (var i = 0; i < 3; i++) cam.target[i] += (-dx * right[i] + dy * up[i]) * s;
    } else {
      cam.az -= dx * 0.008;
      cam.el = Math.max(-1.55, Math.min(1.55, cam.el + dy * 0.008));
    }
    dirty = true;
  });
  function endDrag() { drag = null; canvas.style.cursor = "grab"; }
  canvas.addEventListener("pointerup", endDrag);
  canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("wheel", function (ev) {
    cam.dist *= Math.exp(Math.max(-0.5, Math.min(0.5, ev.deltaY * 0.0015)));
    dirty = true; ev.preventDefault();
  }, { passive: false });
  canvas.addEventListener("dblclick", resetCamera);
  window.addEventListener("resize", function () { dirty = true; drawSpark(); });

  // ------------------------------------------------------------------ the loop
  var last = null;
  function tick(now) {
    if (state.playing) {
      if (last !== null) {
        var t = state.t + Math.min((now - last) / 1000, 0.25) * state.speed;
        if (t >= t1) {
          if (state.loop && span > 0) t = t0 + ((t - t0) % span); else { t = t1; setPlaying(false); }
        }
        setTime(t);
      }
      last = now;
    }
    if (dirty) { dirty = false; render(); }
    window.requestAnimationFrame(tick);
  }

  if (gl) {
    try { setupGL(); } catch (err) { gl = null; $("nogl").hidden = false; $("nogl").textContent = "WebGL error: " + err.message; }
  }
  resetCamera();
  setTime(t0);
  window.rledAnim = {
    setTime: function (t) { setPlaying(false); setTime(t); },
    play: function () { setPlaying(true); },
    pause: function () { setPlaying(false); },
    // what is drawn (the tests take a picture without the arm as the background)
    setVisible: function (arm, ghostOn) {
      state.arm = !!arm; state.ghost = !!ghostOn; $("showghost").checked = state.ghost; dirty = true;
    },
    state: function () {
      return { t: state.t, playing: state.playing, speed: state.speed, renderedT: state.renderedT,
               frames: NF, t0: t0, t1: t1, gl: !!gl, bodies: bodies.length, renders: state.renders };
    },
    data: D,
  };
  var autoplay = !/[?#&]paused\b/.test(location.search + location.hash);
  setPlaying(autoplay && NF > 1);
  window.requestAnimationFrame(tick);
})();
