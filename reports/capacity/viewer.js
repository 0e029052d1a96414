// The report's 3-D viewer: one run's decimated mesh coloured by its accuracy error (distance to
// the GT) beside the GT coloured by its completeness error (distance to the run; drawn as
// points sampled on the GT over its grey mesh, because the GT preview's flat faces are single
// large triangles), both on the pictures' fixed scale [0, 2 tau], with one camera for both views (drag to orbit, wheel to
// zoom, right-drag to pan). Plain script, no modules and no fetch(): it works opened from
// file://. Mesh data arrive as scripts that call surfbenchData({...}) (see
// ablations/report/meshdata.py); the catalogue of runs is window.SURFBENCH_VIEWER.
(function () {
  "use strict";
  var cfg = window.SURFBENCH_VIEWER;
  var root = document.getElementById("viewer");
  if (!cfg || !root) { return; }
  var status = root.querySelector(".viewer-status");
  var select = root.querySelector("select");
  function say(text) { status.textContent = text; }
  if (typeof THREE === "undefined") { say("The viewer's library (three.js) is missing."); return; }

  // surfbenchData is called by each data script while it runs: file it under its src.
  var loaded = {};
  var waiting = {};
  window.surfbenchData = function (data) {
    var src = document.currentScript && document.currentScript.getAttribute("src");
    loaded[src] = data;
  };
  function load(src) {
    if (loaded[src]) { return Promise.resolve(loaded[src]); }
    if (waiting[src]) { return waiting[src]; }
    waiting[src] = new Promise(function (resolve, reject) {
      var s = document.createElement("script");
      s.src = src;
      s.onload = function () {
        delete waiting[src];
        if (loaded[src]) { resolve(loaded[src]); } else { reject(new Error(src + " holds no data")); }
      };
      s.onerror = function () { delete waiting[src]; reject(new Error("cannot load " + src)); };
      document.head.appendChild(s);
    });
    return waiting[src];
  }

  function bytes(b64) {
    var bin = atob(b64);
    var out = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) { out[i] = bin.charCodeAt(i); }
    return out;
  }
  function colours(errorsU8, n) {
    var col = new Float32Array(n * 3);
    var e = bytes(errorsU8);
    for (var v = 0; v < n; v++) {
      var c = cfg.colormap[e[v]];
      col[3 * v] = c[0]; col[3 * v + 1] = c[1]; col[3 * v + 2] = c[2];
    }
    return new THREE.BufferAttribute(col, 3);
  }
  function positions(d, n) {
    var q = new Uint16Array(bytes(d.positions_b64).buffer);
    var pos = new Float32Array(n * 3);
    for (var i = 0; i < n * 3; i++) {
      var k = i % 3;
      pos[i] = d.lo[k] + (q[i] / 65535) * (d.hi[k] - d.lo[k]);
    }
    return new THREE.BufferAttribute(pos, 3);
  }
  function meshGeometry(mesh, errorsU8) {
    var raw = bytes(mesh.indices_b64).buffer;
    var index = mesh.index === "uint16" ? new Uint16Array(raw) : new Uint32Array(raw);
    var g = new THREE.BufferGeometry();
    g.setAttribute("position", positions(mesh, mesh.vertices));
    if (errorsU8) { g.setAttribute("color", colours(errorsU8, mesh.vertices)); }
    g.setIndex(new THREE.BufferAttribute(index, 1));
    g.computeVertexNormals();
    return g;
  }
  function pointsGeometry(points, errorsU8) {
    var g = new THREE.BufferGeometry();
    g.setAttribute("position", positions(points, points.count));
    g.setAttribute("color", colours(errorsU8, points.count));
    return g;
  }

  var canvases = root.querySelectorAll("canvas");
  var renderers, scenes = [], meshes = [[], []];
  try {
    renderers = [0, 1].map(function (i) {
      var r = new THREE.WebGLRenderer({ canvas: canvases[i], antialias: true });
      r.setPixelRatio(window.devicePixelRatio || 1);
      r.setClearColor(0xffffff, 1);
      return r;
    });
  } catch (err) {
    say("WebGL is not available in this browser, so the 3-D viewer cannot draw.");
    return;
  }
  var camera = new THREE.PerspectiveCamera(30, canvases[0].width / canvases[0].height, 0.01, 100);
  camera.up.set(0, 0, 1);
  var light = new THREE.DirectionalLight(0xffffff, 0.65);
  camera.add(light);  // a headlight, as in the pictures
  for (var i = 0; i < 2; i++) {
    var sc = new THREE.Scene();
    sc.add(new THREE.AmbientLight(0xffffff, 0.45));
    scenes.push(sc);
  }
  scenes[0].add(camera);
  function draw() {
    scenes[0].add(camera);  // the light travels with the camera in each scene
    renderers[0].render(scenes[0], camera);
    scenes[1].add(camera);
    renderers[1].render(scenes[1], camera);
  }
  // Linked camera: both canvases steer the one camera.
  var controls = [0, 1].map(function (i) {
    var c = new THREE.OrbitControls(camera, canvases[i]);
    c.addEventListener("change", function () {
      controls.forEach(function (o) { if (o !== c) { o.target.copy(c.target); } });
      draw();
    });
    return c;
  });

  // slot 0: the run's mesh; slot 1: the GT's grey mesh (pushed back in depth) and its points
  function clear(slot) {
    meshes[slot].forEach(function (o) { scenes[slot].remove(o); o.geometry.dispose(); });
    meshes[slot] = [];
  }
  function add(slot, object) { scenes[slot].add(object); meshes[slot].push(object); }
  function showRun(mesh, errors) {
    clear(0);
    add(0, new THREE.Mesh(meshGeometry(mesh, errors.acc_u8_b64), new THREE.MeshLambertMaterial({
      vertexColors: true, side: THREE.DoubleSide,
    })));
  }
  var gtShown = null;
  function showGT(scene, mesh, points, errors) {
    if (gtShown !== scene) {
      clear(1);
      add(1, new THREE.Mesh(meshGeometry(mesh, null), new THREE.MeshLambertMaterial({
        color: 0xd8d8d8, side: THREE.DoubleSide, polygonOffset: true,
        polygonOffsetFactor: 1, polygonOffsetUnits: 1,
      })));
      add(1, new THREE.Points(pointsGeometry(points, errors.comp_u8_b64),
        new THREE.PointsMaterial({ size: 2.5, sizeAttenuation: false, vertexColors: true })));
      gtShown = scene;
    } else {
      meshes[1][1].geometry.setAttribute("color", colours(errors.comp_u8_b64, points.count));
    }
  }
  function frame(mesh) {
    var lo = new THREE.Vector3().fromArray(mesh.lo), hi = new THREE.Vector3().fromArray(mesh.hi);
    var centre = lo.clone().add(hi).multiplyScalar(0.5);
    var radius = hi.clone().sub(lo).length() / 2;
    var d = new THREE.Vector3().fromArray(cfg.direction).normalize();
    camera.position.copy(centre).addScaledVector(d, radius / Math.sin(Math.PI / 12) * 1.05);
    controls.forEach(function (c) { c.target.copy(centre); c.update(); });
  }

  var framedScene = null;
  function show(index) {
    var run = cfg.runs[index];
    say("loading " + run.label + " …");
    var gt = cfg.gt[run.scene];  // [GT preview, GT points]
    Promise.all([load(run.preview), load(run.errors), load(gt[0]), load(gt[1])]).then(function (d) {
      showRun(d[0], d[1]);
      showGT(run.scene, d[2], d[3], d[1]);
      if (framedScene !== run.scene) { frame(d[2]); framedScene = run.scene; }
      draw();
      say("showing " + run.label + ": " + d[0].faces + " triangles; the GT as " + d[3].count +
          " points; " + run.against);
    }).catch(function (err) { say("cannot show " + run.label + ": " + err.message); });
  }
  cfg.runs.forEach(function (run, i) {
    var o = document.createElement("option");
    o.value = String(i);
    o.textContent = run.label;
    select.appendChild(o);
  });
  select.addEventListener("change", function () { show(Number(select.value)); });
  if (cfg.runs.length) { select.value = String(cfg.start); show(cfg.start); }
})();
