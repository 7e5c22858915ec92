/* The VR player of `study serve` (study/survey/player.py): plain WebGL and WebXR, no library.

   The clip is a 360-degree equirectangular video: the centre of the image is straight ahead, x grows with
   yaw to the right (-180 to 180 degrees across the width), y with elevation downward (90 up at the top,
   -90 at the bottom). It is drawn on the inside of a sphere around the eye; only the head's rotation moves
   the view (the sphere follows the head's position: the clip was rendered from one eye point).

   World frame: WebXR's, right-handed: x right, y up, the view looking along -z. Quaternions are [x, y, z, w].
   The recording's quaternions are Unity's (left-handed, z forward): mirroring z maps a rotation by an angle
   about (ax, ay, az) to one by minus that angle about (ax, ay, -az), i.e. (x, y, z, w) -> (-x, -y, z, w);
   study.ingest.read_headset then reads yaw positive turning right and pitch positive looking down.

   In an immersive-vr session the head pose is the viewer pose in the 'local' reference space (straight
   ahead is where the headset pointed when the session started); without one, dragging with a mouse or a
   finger (or the arrow keys) turns the view. Either way every animation frame while the clip plays logs
   the video's currentTime (the clip's frame k is at k / fps seconds) and the head's rotation; when the
   clip ends, or on Finish, the log goes to the server as CSV. */
(function () {
  "use strict";

  var FALLBACK_FOV_DEG = 75; // vertical field of view of the in-page view
  var RADIUS = 50; // of the sphere: any radius between the near and far planes looks the same
  var KEY_STEP_DEG = 5;
  var MAX_PITCH_DEG = 89;
  var COLUMNS = "time_s,qx,qy,qz,qw,clock_ms";

  var root = document.getElementById("player");
  var canvas = document.getElementById("view");
  var video = document.getElementById("clip");
  var statusLine = document.getElementById("status");
  var enterButton = document.getElementById("enter-vr");
  var startButton = document.getElementById("start");
  var finishButton = document.getElementById("finish");
  var retryButton = document.getElementById("retry");
  var code = root.dataset.code;

  // ------------------------------------------------------------ state shown to the researcher (and tests)

  var state = "loading";
  function setState(next, message) {
    state = next;
    document.body.dataset.state = next;
    if (message) {
      statusLine.textContent = message;
    }
    var before = next === "loading" || next === "ready" || next === "paused";
    startButton.hidden = !before;
    startButton.disabled = next === "loading";
    enterButton.disabled = next === "loading";
    if (!before) {
      enterButton.hidden = true;
    } else if (xrSupported) {
      enterButton.hidden = false;
    }
    finishButton.hidden = !(next === "playing" || next === "paused");
    retryButton.hidden = next !== "failed";
  }
  setState("loading");

  // ------------------------------------------------------------ rotations

  var DEG = Math.PI / 180;

  function multiply(a, b) {
    return [
      a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
      a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
      a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
      a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
    ];
  }

  function axisAngle(axis, radians) {
    var s = Math.sin(radians / 2);
    return [axis[0] * s, axis[1] * s, axis[2] * s, Math.cos(radians / 2)];
  }

  /* The head's rotation (WebXR frame) turned yawDeg to the right, then pitchDeg down, without roll. */
  function lookQuaternion(yawDeg, pitchDeg) {
    // Turning right is a negative rotation about +y; looking down a negative one about +x.
    return multiply(axisAngle([0, 1, 0], -yawDeg * DEG), axisAngle([1, 0, 0], -pitchDeg * DEG));
  }

  /* A WebXR (right-handed) rotation as the Unity (left-handed, z mirrored) quaternion of the same turn. */
  function unityQuaternion(q) {
    return [-q[0], -q[1], q[2], q[3]];
  }

  function arrayOf(point) {
    return [point.x, point.y, point.z, point.w];
  }

  /* The view matrix (column-major) of a head rotation q: its inverse, the transpose; no translation. */
  function viewMatrix(q) {
    var x = q[0], y = q[1], z = q[2], w = q[3];
    var r = [
      [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ];
    // Column j of the transpose is row j of r.
    return new Float32Array([
      r[0][0], r[0][1], r[0][2], 0,
      r[1][0], r[1][1], r[1][2], 0,
      r[2][0], r[2][1], r[2][2], 0,
      0, 0, 0, 1,
    ]);
  }

  function perspective(fovyDeg, aspect, near, far) {
    var f = 1 / Math.tan((fovyDeg * DEG) / 2);
    var m = new Float32Array(16);
    m[0] = f / aspect;
    m[5] = f;
    m[10] = (far + near) / (near - far);
    m[11] = -1;
    m[14] = (2 * far * near) / (near - far);
    return m;
  }

  // ------------------------------------------------------------ WebGL: a sphere textured by the video

  var gl = canvas.getContext("webgl", { xrCompatible: !!navigator.xr, alpha: false, antialias: false });
  if (!gl) {
    setState("failed", "This browser offers no WebGL: the clip cannot be shown.");
    retryButton.hidden = true;
    return;
  }

  function shader(type, source) {
    var s = gl.createShader(type);
    gl.shaderSource(s, source);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
      throw new Error("shader: " + gl.getShaderInfoLog(s));
    }
    return s;
  }

  var program = gl.createProgram();
  gl.attachShader(
    program,
    shader(
      gl.VERTEX_SHADER,
      "attribute vec3 position; attribute vec2 uv; uniform mat4 projection; uniform mat4 view;" +
        "varying vec2 vUv; void main() { vUv = uv; gl_Position = projection * view * vec4(position, 1.0); }",
    ),
  );
  gl.attachShader(
    program,
    shader(
      gl.FRAGMENT_SHADER,
      "precision mediump float; uniform sampler2D frame; varying vec2 vUv;" +
        "void main() { gl_FragColor = texture2D(frame, vUv); }",
    ),
  );
  gl.linkProgram(program);
  var uProjection = gl.getUniformLocation(program, "projection");
  var uView = gl.getUniformLocation(program, "view");
  var aPosition = gl.getAttribLocation(program, "position");
  var aUv = gl.getAttribLocation(program, "uv");

  /* A latitude-longitude sphere whose texture coordinates are the equirectangular image's:
     u = 0.5 + yaw / 360 (yaw positive to the right), v = 0.5 - elevation / 180 (v = 0 the image's top row). */
  function sphere(columns, rows) {
    var positions = [], uvs = [], indices = [];
    for (var j = 0; j <= rows; j++) {
      var v = j / rows, elevation = (0.5 - v) * Math.PI;
      for (var i = 0; i <= columns; i++) {
        var u = i / columns, yaw = (u - 0.5) * 2 * Math.PI;
        // Straight ahead is -z; yaw to the right goes towards +x; elevation towards +y.
        positions.push(
          RADIUS * Math.cos(elevation) * Math.sin(yaw),
          RADIUS * Math.sin(elevation),
          -RADIUS * Math.cos(elevation) * Math.cos(yaw),
        );
        uvs.push(u, v);
      }
    }
    for (j = 0; j < rows; j++) {
      for (i = 0; i < columns; i++) {
        var a = j * (columns + 1) + i, b = a + columns + 1;
        indices.push(a, b, a + 1, a + 1, b, b + 1);
      }
    }
    return { positions: new Float32Array(positions), uvs: new Float32Array(uvs), indices: new Uint16Array(indices) };
  }

  var mesh = sphere(96, 48);
  var positionBuffer = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, positionBuffer);
  gl.bufferData(gl.ARRAY_BUFFER, mesh.positions, gl.STATIC_DRAW);
  var uvBuffer = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, uvBuffer);
  gl.bufferData(gl.ARRAY_BUFFER, mesh.uvs, gl.STATIC_DRAW);
  var indexBuffer = gl.createBuffer();
  gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, indexBuffer);
  gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, mesh.indices, gl.STATIC_DRAW);

  var texture = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, texture);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB, 1, 1, 0, gl.RGB, gl.UNSIGNED_BYTE, new Uint8Array([40, 40, 40]));
  // The frame's size is no power of two: WebGL 1 then needs clamping and no mipmaps.
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
  gl.disable(gl.CULL_FACE); // seen from inside
  gl.disable(gl.DEPTH_TEST); // one surface
  gl.clearColor(0, 0, 0, 1);

  // A new texture only for a new video frame where the browser says when one comes (a 2880 x 1440 upload
  // at every one of 90 display frames a second would cost the headset frames); else at every frame.
  var watchesFrames = typeof video.requestVideoFrameCallback === "function";
  var newFrame = true;
  if (watchesFrames) {
    var onVideoFrame = function () {
      newFrame = true;
      video.requestVideoFrameCallback(onVideoFrame);
    };
    video.requestVideoFrameCallback(onVideoFrame);
    video.addEventListener("seeked", function () {
      newFrame = true;
    });
  }

  function updateTexture() {
    if (video.readyState < 2 || (watchesFrames && !newFrame)) {
      return;
    }
    newFrame = false;
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB, gl.RGB, gl.UNSIGNED_BYTE, video);
  }

  function draw(projection, view) {
    gl.useProgram(program);
    gl.bindBuffer(gl.ARRAY_BUFFER, positionBuffer);
    gl.enableVertexAttribArray(aPosition);
    gl.vertexAttribPointer(aPosition, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, uvBuffer);
    gl.enableVertexAttribArray(aUv);
    gl.vertexAttribPointer(aUv, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, indexBuffer);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.uniformMatrix4fv(uProjection, false, projection);
    gl.uniformMatrix4fv(uView, false, view);
    gl.drawElements(gl.TRIANGLES, mesh.indices.length, gl.UNSIGNED_SHORT, 0);
  }

  // ------------------------------------------------------------ the log

  var rows = [];
  var lastTick = -1; // the last logged time in 0.1 ms: read_headset needs times that increase
  var recording = false;
  var head = lookQuaternion(0, 0); // the latest head rotation, WebXR frame

  function log(clockMs, q) {
    head = q;
    // Only while the clip plays, and only a later time than the last row's: a repeated currentTime
    // (no new media time since the last display frame) or a jump back would not be a time base.
    if (!recording || video.paused || video.seeking) {
      return;
    }
    logRow(video.currentTime, clockMs, q);
  }

  function logRow(seconds, clockMs, q) {
    var tick = Math.round(seconds * 1e4);
    if (tick <= lastTick) {
      return;
    }
    lastTick = tick;
    var u = unityQuaternion(q);
    rows.push(
      (tick / 1e4).toFixed(4) + "," + u[0].toFixed(6) + "," + u[1].toFixed(6) + "," + u[2].toFixed(6) + "," +
        u[3].toFixed(6) + "," + clockMs.toFixed(1),
    );
  }

  function csv() {
    return COLUMNS + "\n" + rows.join("\n") + "\n";
  }

  function upload() {
    recording = false;
    if (!rows.length) {
      setState("ready", "Nothing was recorded yet: play the clip first.");
      return;
    }
    setState("uploading", "Uploading " + rows.length + " samples...");
    fetch(root.dataset.upload, {
      method: "POST",
      body: csv(),
      headers: { "Content-Type": "text/csv" },
      credentials: "same-origin",
      cache: "no-store",
    })
      .then(function (response) {
        return response.text().then(function (text) {
          return { status: response.status, text: text };
        });
      })
      .then(
        function (reply) {
          if (reply.status === 201) {
            var stored = JSON.parse(reply.text);
            setState(
              "uploaded",
              "Stored " + stored.samples + " samples (" + stored.from_s.toFixed(2) + " to " +
                stored.to_s.toFixed(2) + " s of the clip) as " + stored.file + ". Thank you.",
            );
          } else if (reply.status === 409) {
            setState("refused", reply.text);
          } else {
            setState("failed", "The upload failed (" + reply.status + "): " + reply.text);
          }
        },
        function (error) {
          setState("failed", "The upload failed: " + error.message + " (is the server still running?)");
        },
      );
  }

  // ------------------------------------------------------------ playing

  function begin() {
    recording = true;
    setState("playing", "Recording " + code + ".");
    video.play().catch(function (error) {
      recording = false;
      setState("paused", "The clip did not start: " + error.message);
    });
  }

  function finish() {
    if (state !== "playing" && state !== "paused") {
      return;
    }
    video.pause();
    if (xrSession) {
      xrSession.end();
    }
    upload();
  }

  video.addEventListener("ended", function () {
    if (!recording) {
      return;
    }
    // The clip's end, with the last head rotation: the recording covers the clip's last frame.
    logRow(video.duration, performance.now(), head);
    if (xrSession) {
      xrSession.end();
    }
    upload();
  });

  function ready() {
    if (state !== "loading") {
      return;
    }
    if (root.dataset.recorded) {
      // The server refuses a second recording of a code: say so before anyone watches the clip for nothing.
      setState("refused");
      startButton.hidden = true;
      return;
    }
    setState(
      "ready",
      "Participant " + code + ": ready. " +
        (xrSupported
          ? "Enter VR to start in the headset (or Play here to watch in this window, dragging to look around)."
          : "Drag to look around; Play here to start."),
    );
  }

  video.addEventListener("loadeddata", ready);
  if (video.readyState >= 2) {
    ready();
  }
  video.addEventListener("error", function () {
    var error = video.error;
    setState("failed", "The clip cannot be played here" + (error ? " (" + error.message + ")" : "") + ".");
    retryButton.hidden = true;
  });

  startButton.addEventListener("click", function () {
    canvas.focus();
    begin();
  });
  finishButton.addEventListener("click", finish);
  retryButton.addEventListener("click", upload);

  // ------------------------------------------------------------ in the page: drag, touch or arrow keys

  var look = { yaw: 0, pitch: 0 };
  var drag = null;

  function turn(yawDeg, pitchDeg) {
    look.yaw += yawDeg;
    look.pitch = Math.max(-MAX_PITCH_DEG, Math.min(MAX_PITCH_DEG, look.pitch + pitchDeg));
  }

  // The scene is grabbed: dragging it to the left turns the view right, dragging it up looks down,
  // by the angle that keeps the point under the pointer under it.
  canvas.addEventListener("pointerdown", function (event) {
    drag = { id: event.pointerId, x: event.clientX, y: event.clientY };
    canvas.setPointerCapture(event.pointerId);
    event.preventDefault();
  });
  canvas.addEventListener("pointermove", function (event) {
    if (!drag || event.pointerId !== drag.id) {
      return;
    }
    var perPixel = FALLBACK_FOV_DEG / canvas.clientHeight;
    turn(-(event.clientX - drag.x) * perPixel, -(event.clientY - drag.y) * perPixel);
    drag.x = event.clientX;
    drag.y = event.clientY;
  });
  function release(event) {
    if (drag && event.pointerId === drag.id) {
      drag = null;
    }
  }
  canvas.addEventListener("pointerup", release);
  canvas.addEventListener("pointercancel", release);
  canvas.addEventListener("keydown", function (event) {
    var step = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] }[event.key];
    if (step) {
      turn(step[0] * KEY_STEP_DEG, step[1] * KEY_STEP_DEG);
      event.preventDefault();
    }
  });

  function resize() {
    var ratio = window.devicePixelRatio || 1;
    var width = Math.max(1, Math.round(canvas.clientWidth * ratio));
    var height = Math.max(1, Math.round(canvas.clientHeight * ratio));
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
  }

  function onFrame(time) {
    if (xrSession) {
      return; // the session's frames draw and log now; this loop starts again when it ends
    }
    window.requestAnimationFrame(onFrame);
    resize();
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, canvas.width, canvas.height);
    updateTexture();
    gl.clear(gl.COLOR_BUFFER_BIT);
    var q = lookQuaternion(look.yaw, look.pitch);
    draw(perspective(FALLBACK_FOV_DEG, canvas.width / canvas.height, 0.1, 1000), viewMatrix(q));
    log(time, q);
  }
  window.requestAnimationFrame(onFrame);

  // ------------------------------------------------------------ in a headset: an immersive-vr session

  var xrSupported = false;
  var xrSession = null;
  var xrSpace = null;

  if (navigator.xr && typeof navigator.xr.isSessionSupported === "function") {
    navigator.xr.isSessionSupported("immersive-vr").then(
      function (supported) {
        xrSupported = supported;
        if (state === "ready") {
          state = "loading";
          ready(); // again, to offer Enter VR
        } else if (state === "loading" || state === "paused") {
          setState(state);
        }
      },
      function () {
        xrSupported = false;
      },
    );
  }

  enterButton.addEventListener("click", function () {
    navigator.xr.requestSession("immersive-vr").then(startSession, function (error) {
      statusLine.textContent = "Could not enter VR: " + error.message;
    });
  });

  function startSession(session) {
    xrSession = session;
    session.addEventListener("end", onSessionEnd);
    var compatible = gl.getContextAttributes().xrCompatible ? Promise.resolve() : gl.makeXRCompatible();
    compatible
      .then(function () {
        session.updateRenderState({ baseLayer: new XRWebGLLayer(session, gl) });
        return session.requestReferenceSpace("local");
      })
      .then(
        function (space) {
          xrSpace = space;
          session.requestAnimationFrame(onXRFrame);
        },
        function (error) {
          statusLine.textContent = "Could not start VR: " + error.message;
          session.end();
        },
      );
  }

  function onXRFrame(time, frame) {
    var session = frame.session;
    session.requestAnimationFrame(onXRFrame);
    var pose = frame.getViewerPose(xrSpace);
    if (!pose) {
      return; // tracking lost for this frame: nothing to draw, nothing to log
    }
    if (state === "ready" || state === "paused") {
      begin(); // the clip starts with the first tracked frame, so its time 0 has a head pose
    }
    var layer = session.renderState.baseLayer;
    gl.bindFramebuffer(gl.FRAMEBUFFER, layer.framebuffer);
    updateTexture();
    gl.clear(gl.COLOR_BUFFER_BIT);
    for (var i = 0; i < pose.views.length; i++) {
      var view = pose.views[i];
      var viewport = layer.getViewport(view);
      gl.viewport(viewport.x, viewport.y, viewport.width, viewport.height);
      // The eye's rotation only: the clip has no parallax to show.
      draw(view.projectionMatrix, viewMatrix(arrayOf(view.transform.orientation)));
    }
    log(time, arrayOf(pose.transform.orientation));
  }

  function onSessionEnd() {
    xrSession = null;
    xrSpace = null;
    if (state === "playing") {
      video.pause();
      setState(
        "paused",
        "Left VR at " + video.currentTime.toFixed(1) + " s of the clip: Enter VR to go on, or Finish to upload.",
      );
    }
    window.requestAnimationFrame(onFrame);
  }

  // For the researcher's console and the tests: what the page does, read only.
  window.studyPlayer = {
    get state() {
      return state;
    },
    get samples() {
      return rows.length;
    },
    get look() {
      return { yaw: look.yaw, pitch: look.pitch };
    },
    get xr() {
      return xrSession !== null;
    },
    lookQuaternion: lookQuaternion,
    unityQuaternion: unityQuaternion,
  };
})();
