// Side by side: the student's and the expert reference's joint angles at the same normalised
// time, drawn on one schematic body (angles from the analysis JSON; no expert video needed).
"use strict";
window.SideBySide = (function () {
  var data = JSON.parse(document.getElementById("side-data").textContent || "{}");
  var canvas = document.getElementById("side"), slider = document.getElementById("side-time");
  var label = document.getElementById("side-label"), pick = document.getElementById("side-stroke");
  var playButton = document.getElementById("side-play");
  var strokes = (data.strokes || []).filter(function (s) { return s.time_norm.length; });
  var current = 0, timer = null;
  if (!canvas || !strokes.length) { if (canvas) { canvas.hidden = true; } return null; }
  var ctx = canvas.getContext("2d");

  function rad(deg) { return (deg || 0) * Math.PI / 180; }
  function rot(v, a) { return [v[0] * Math.cos(a) - v[1] * Math.sin(a), v[0] * Math.sin(a) + v[1] * Math.cos(a)]; }
  function add(p, v, k) { return [p[0] + k * v[0], p[1] + k * v[1]]; }
  function value(series, name, i) {
    var values = series[name] || [];
    for (var d = 0; d < values.length; d++) {  // the nearest known value
      if (values[i - d] != null) { return values[i - d]; }
      if (values[i + d] != null) { return values[i + d]; }
    }
    return 0;
  }

  function figure(series, i, cx, colour, title) {
    var T = 62, pelvis = [cx, 150];
    var lean = rad(value(series, "trunk_lean", i));
    var up = [Math.sin(lean), -Math.cos(lean)], down = [-up[0], -up[1]];
    var neck = add(pelvis, up, T);
    var tilt = rot([1, 0], -rad(value(series, "shoulder_tilt", i)));
    var rs = add(neck, tilt, 0.35 * T), ls = add(neck, tilt, -0.35 * T);
    var arm = rot(down, -rad(value(series, "shoulder", i)));
    var elbow = add(rs, arm, 0.65 * T);
    var wrist = add(elbow, rot(arm, -rad(value(series, "elbow", i))), 0.5 * T);
    var lElbow = add(ls, rot(down, rad(15)), 0.65 * T), lWrist = add(lElbow, rot(down, rad(5)), 0.5 * T);
    var side = [-up[1], up[0]];
    var rh = add(pelvis, side, -0.2 * T), lh = add(pelvis, side, 0.2 * T);
    function leg(hip, hipName, kneeName, outward) {
      var thigh = rot(down, outward * rad(value(series, hipName, i)) / 2);
      var knee = add(hip, thigh, 0.85 * T);
      var ankle = add(knee, rot(thigh, -outward * rad(Math.abs(value(series, kneeName, i)))), 0.85 * T);
      return [hip, knee, ankle];
    }
    var lines = [[pelvis, neck], [ls, rs], [rs, elbow, wrist], [ls, lElbow, lWrist], [lh, rh],
                 leg(rh, "right_hip", "right_knee", -1), leg(lh, "left_hip", "left_knee", 1)];
    ctx.strokeStyle = colour; ctx.lineWidth = 4; ctx.lineCap = "round";
    lines.forEach(function (pts) {
      ctx.beginPath(); ctx.moveTo(pts[0][0], pts[0][1]);
      pts.slice(1).forEach(function (p) { ctx.lineTo(p[0], p[1]); });
      ctx.stroke();
    });
    ctx.beginPath(); ctx.arc(neck[0] + 0.3 * T * up[0], neck[1] + 0.3 * T * up[1], 0.18 * T, 0, 2 * Math.PI); ctx.stroke();
    ctx.fillStyle = "#222"; ctx.font = "14px sans-serif"; ctx.fillText(title, cx - 40, 20);
  }

  function draw() {
    var s = strokes[current], n = s.time_norm.length;
    var i = Math.min(n - 1, Math.round(slider.value / 1000 * (n - 1)));
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    figure(s.student, i, canvas.width * 0.27, "#1f77b4", "student");
    figure(s.expert, i, canvas.width * 0.73, "#2ca02c", "expert");
    label.textContent = "t = " + s.time_norm[i].toFixed(2) + " (contact at 0)";
  }

  function play() {
    if (timer) { clearInterval(timer); timer = null; playButton.textContent = "play"; return; }
    playButton.textContent = "pause";
    timer = setInterval(function () {
      slider.value = (parseInt(slider.value, 10) + 20) % 1001; draw();
    }, 40);
  }

  function select(k) {
    current = Math.max(0, Math.min(strokes.length - 1, k));
    if (pick) { pick.value = String(current); }
    draw();
  }

  slider.addEventListener("input", draw);
  playButton.addEventListener("click", play);
  if (pick) { pick.addEventListener("change", function () { select(parseInt(pick.value, 10)); }); }
  draw();
  return {select: select};
})();
