// A stored cloud in 3D (WebGL points, coloured by height): drag to turn, wheel to zoom.
"use strict";
(async function () {
  const canvas = document.getElementById("cloud");
  if (!canvas) { return; }
  const gl = canvas.getContext("webgl");
  const response = await fetch(canvas.dataset.src);
  if (!gl || !response.ok) { canvas.replaceWith(document.createTextNode("3D view not available")); return; }
  const xyz = new Float32Array(await response.arrayBuffer());
  const n = xyz.length / 3;
  let zmin = Infinity, zmax = -Infinity, r = 1;
  for (let i = 0; i < n; i++) {
    const z = xyz[3 * i + 2]; zmin = Math.min(zmin, z); zmax = Math.max(zmax, z);
    r = Math.max(r, Math.hypot(xyz[3 * i], xyz[3 * i + 1], z));
  }
  const shader = (type, src) => { const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s); return s; };
  const program = gl.createProgram();
  gl.attachShader(program, shader(gl.VERTEX_SHADER, `
    attribute vec3 p; uniform mat3 rot; uniform float scale, zmin, zspan, aspect; varying float h;
    void main() { vec3 q = rot * p * scale; gl_Position = vec4(q.x / aspect, q.y, q.z * 0.1, 1.0);
                  gl_PointSize = 2.0; h = (p.z - zmin) / zspan; }`));
  gl.attachShader(program, shader(gl.FRAGMENT_SHADER, `
    precision mediump float; varying float h;
    void main() { gl_FragColor = vec4(clamp(1.5 - abs(4.0 * h - 3.0), 0.0, 1.0),
                                      clamp(1.5 - abs(4.0 * h - 2.0), 0.0, 1.0),
                                      clamp(1.5 - abs(4.0 * h - 1.0), 0.0, 1.0), 1.0); }`));
  gl.linkProgram(program); gl.useProgram(program);
  gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
  gl.bufferData(gl.ARRAY_BUFFER, xyz, gl.STATIC_DRAW);
  const p = gl.getAttribLocation(program, "p");
  gl.enableVertexAttribArray(p); gl.vertexAttribPointer(p, 3, gl.FLOAT, false, 0, 0);
  const u = (name) => gl.getUniformLocation(program, name);
  gl.uniform1f(u("zmin"), zmin); gl.uniform1f(u("zspan"), Math.max(zmax - zmin, 1));
  gl.uniform1f(u("aspect"), canvas.width / canvas.height);
  let yaw = 0.6, pitch = -0.9, zoom = 1;
  function draw() {
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    // column-major: rotate about z by yaw, then about x by pitch
    gl.uniformMatrix3fv(u("rot"), false, [cy, sy * cp, sy * sp, -sy, cy * cp, cy * sp, 0, -sp, cp]);
    gl.uniform1f(u("scale"), zoom * 0.9 / r);
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.12, 0.13, 0.15, 1); gl.enable(gl.DEPTH_TEST);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.drawArrays(gl.POINTS, 0, n);
  }
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) { return; }
    yaw += (e.clientX - drag[0]) * 0.01; pitch += (e.clientY - drag[1]) * 0.01; drag = [e.clientX, e.clientY]; draw();
  });
  canvas.addEventListener("wheel", (e) => { e.preventDefault(); zoom *= e.deltaY < 0 ? 1.1 : 1 / 1.1; draw(); }, { passive: false });
  canvas.dataset.points = n;
  draw();
})();
