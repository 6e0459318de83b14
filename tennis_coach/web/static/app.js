// tennis_coach pages: uploads with live progress (student page), stroke seeking (clip page).
"use strict";
var TennisCoach = (function () {
  function text(el, value) { el.textContent = value; }

  function showStatus(li, s) {
    var bar = li.querySelector("progress"), state = li.querySelector(".state");
    li.dataset.state = s.status;
    if (s.status === "running" && s.frames_total) {
      bar.max = s.frames_total; bar.value = s.frames_done;
      text(state, "analyzing: frame " + s.frames_done + " of " + s.frames_total);
    } else if (s.status === "running" || s.status === "queued") {
      bar.removeAttribute("value");
      text(state, s.status === "queued" ? "waiting for a worker" : "analyzing");
    } else if (s.status === "done") {
      bar.max = 1; bar.value = 1;
      text(state, s.scores.length ? "done: score " + s.scores.map(function (x) {
        return Math.round(x); }).join(", ") : "done: no stroke scored");
    } else {
      bar.max = 1; bar.value = 0;
      li.classList.add("failed");
      text(state, "failed: " + s.error);
    }
    return s.status === "done" || s.status === "failed";
  }

  function poll(li, onDone) {
    fetch(li.dataset.status, {credentials: "same-origin"}).then(function (r) {
      if (!r.ok) { throw new Error(r.status + " " + r.statusText); }
      return r.json();
    }).then(function (s) {
      if (showStatus(li, s)) { if (onDone) { onDone(s); } return; }
      setTimeout(function () { poll(li, onDone); }, 400);
    }).catch(function () { setTimeout(function () { poll(li, onDone); }, 1500); });
  }

  function upload(zone, file) {
    var list = zone.parentNode.querySelector(".clips");
    var li = document.createElement("li");
    li.className = "clip";
    li.innerHTML = '<a></a> <progress max="1"></progress> <span class="state">uploading</span>';
    text(li.querySelector("a"), file.name);
    list.appendChild(li);
    fetch(zone.dataset.upload, {method: "POST", body: file, credentials: "same-origin",
                                headers: {"X-File-Name": encodeURIComponent(file.name)}})
      .then(function (r) {
        return r.text().then(function (body) {
          if (!r.ok) { throw new Error(body || r.statusText); }
          return JSON.parse(body);
        });
      }).then(function (made) {
        li.querySelector("a").href = made.url;
        li.dataset.clip = made.clip;
        watch();
      }).catch(function (error) {
        li.classList.add("failed");
        li.querySelector("progress").value = 0;
        text(li.querySelector(".state"), "refused: " + error.message);
      });
  }

  // The student page asks for all its clips' states in one request (every 400 ms while one
  // is unfinished), not one request per clip: 30 uploads make 2.5 requests a second, not 75.
  var statusesUrl = null, timer = null;

  function watch(delay) {
    if (statusesUrl && timer === null) { timer = setTimeout(refresh, delay || 0); }
  }

  function unfinished() {
    return Array.prototype.some.call(document.querySelectorAll("li.clip[data-clip]"),
      function (li) { return li.dataset.state !== "done" && li.dataset.state !== "failed"; });
  }

  function refresh() {
    fetch(statusesUrl, {credentials: "same-origin"}).then(function (r) {
      if (!r.ok) { throw new Error(r.status + " " + r.statusText); }
      return r.json();
    }).then(function (states) {
      timer = null;
      states.forEach(function (s) {
        var li = document.querySelector('li.clip[data-clip="' + s.clip + '"]');
        if (li) { showStatus(li, s); }
      });
      if (unfinished()) { watch(400); }
    }).catch(function () { timer = null; watch(1500); });
  }

  function studentPage() {
    document.querySelectorAll(".drop").forEach(function (zone) {
      var input = zone.querySelector("input[type=file]");
      zone.addEventListener("dragover", function (e) { e.preventDefault(); zone.classList.add("over"); });
      zone.addEventListener("dragleave", function () { zone.classList.remove("over"); });
      zone.addEventListener("drop", function (e) {
        e.preventDefault(); zone.classList.remove("over");
        Array.prototype.forEach.call(e.dataTransfer.files, function (f) { upload(zone, f); });
      });
      input.addEventListener("change", function () {
        Array.prototype.forEach.call(input.files, function (f) { upload(zone, f); });
        input.value = "";
      });
    });
    var sessions = document.querySelector(".sessions[data-statuses]");
    statusesUrl = sessions ? sessions.dataset.statuses : null;
    watch();
  }

  function clipPage() {
    var video = document.getElementById("video");
    document.querySelectorAll("button.stroke").forEach(function (button) {
      button.addEventListener("click", function () {
        if (video) { video.currentTime = parseFloat(button.dataset.seek); video.play(); }
        if (window.SideBySide) { window.SideBySide.select(parseInt(button.dataset.index, 10)); }
      });
    });
    document.querySelectorAll("div.clip[data-reload]").forEach(function (el) {
      poll(el, function () { window.location.reload(); });
    });
  }

  return {studentPage: studentPage, clipPage: clipPage};
})();
