// The operator console's page: state and log records over a WebSocket, actions as POST /api/operator.
"use strict";
const token = new URLSearchParams(location.search).get("token");
const withToken = (path) => token ? path + (path.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token) : path;
const $ = (id) => document.getElementById(id);
let state = null;
let framesTimer = null;

function text(tag, content, attrs = {}) {
  const element = document.createElement(tag);
  element.textContent = content;
  for (const [key, value] of Object.entries(attrs)) element.setAttribute(key, value);
  return element;
}

async function act(body) {
  const headers = {"Content-Type": "application/json"};
  if (token) headers["X-Console-Token"] = token;
  const response = await fetch("/api/operator", {method: "POST", headers, body: JSON.stringify(body)});
  const answer = await response.json().catch(() => ({error: response.statusText}));
  const message = $("message");
  message.classList.toggle("error", !response.ok);
  message.textContent = `${body.action}: ${response.ok ? answer.changed : answer.error}`;
  return response.ok;
}

function showState(next) {
  state = next;
  window.consoleStates = (window.consoleStates || 0) + 1;  // how many states arrived (the browser test waits on it)
  $("scenario").textContent = `${state.scenario} (${state.backend})`;
  const status = $("run-status");
  status.textContent = state.status + (state.reason ? `: ${state.reason}` : "");
  status.dataset.status = state.status;
  $("sim-time").textContent = state.sim_time_s.toFixed(2);
  $("ticks").textContent = state.ticks;
  $("pace").textContent = state.pace ? `pace ${state.pace}x` : "";
  showTree(state);
  showDecision(state.decision);
  showTable($("blackboard"), state.blackboard);
  const safety = state.safety;
  showTable($("safety"), {"e-stop": safety.estop || "off", "clipped commands": safety.clipped,
    "bus faults": safety.bus_faults,
    "last incident": safety.incidents.length ? describeIncident(safety.incidents[safety.incidents.length - 1]) : "none"});
  fillChoices($("expression-choice"), state.expressions);
  fillChoices($("target-choice"), state.gaze_targets);
  showCameras(state.cameras);
}

function describeIncident(item) {
  return `${item.sim_time_s.toFixed(2)} s ${item.kind} ${item.subject}${item.detail ? ": " + item.detail : ""}`;
}

function fillChoices(select, names) {
  if (!names || select.options.length === names.length) return;
  select.replaceChildren(...names.map((name) => text("option", name)));
}

function showTree(current) {
  const tree = $("tree");
  const items = current.nodes.map((node) => {
    const item = document.createElement("li");
    item.dataset.status = node.status;
    item.dataset.id = node.id;
    item.style.paddingLeft = `${node.depth * 1.2 + 0.3}em`;
    item.append(text("span", node.shown, {class: "status"}), text("span", node.label, {class: "label"}));
    if (node.said !== undefined && !node.label.includes(node.said)) item.append(text("span", `said "${node.said}"`, {class: "said"}));
    if (node.message && node.status !== "SUCCESS") item.append(text("span", node.message, {class: "message"}));
    return item;
  });
  tree.replaceChildren(...items);
  const failure = current.last_failure;
  $("last-failure").textContent = failure ? `last failure at ${failure.sim_time_s.toFixed(2)} s: ${failure.node}` + (failure.reason ? `: ${failure.reason}` : "") : "";
  const choice = $("node-choice");
  const running = current.nodes.filter((node) => node.status === "RUNNING" && !current.nodes.some(
    (other) => other.depth === node.depth + 1 && other.status === "RUNNING" && isChild(current.nodes, node, other)));
  const wanted = running.map((node) => `${node.id}|${node.label}`).join(",");
  if (choice.dataset.wanted !== wanted) {
    choice.dataset.wanted = wanted;
    choice.replaceChildren(...running.map((node) => text("option", `${node.label} (${node.id})`, {value: node.id})));
  }
}

function isChild(nodes, parent, child) {
  const start = nodes.indexOf(parent);
  for (let index = start + 1; index < nodes.length && nodes[index].depth > parent.depth; index++) {
    if (nodes[index] === child) return true;
  }
  return false;
}

function showDecision(decision) {
  const panel = $("decision");
  panel.hidden = !decision;
  if (!decision) { panel.dataset.node = ""; return; }
  const key = decision.node + "|" + decision.question;
  if (panel.dataset.node === key) return;
  panel.dataset.node = key;
  $("question").textContent = decision.question;
  $("decision-default").textContent = `nobody answers by ${decision.deadline_s.toFixed(1)} s: ${decision.default}`;
  $("options").replaceChildren(...decision.options.map((option) => {
    const button = text("button", option, {"data-option": option});
    button.addEventListener("click", () => act({action: "choose", option}));
    return button;
  }));
}

function showTable(table, values) {
  table.replaceChildren(...Object.entries(values).map(([key, value]) => {
    const row = document.createElement("tr");
    row.append(text("td", key), text("td", typeof value === "string" ? value : JSON.stringify(value)));
    return row;
  }));
}

function showCameras(names) {
  const holder = $("cameras");
  if (holder.dataset.names === names.join(",")) return;
  holder.dataset.names = names.join(",");
  holder.replaceChildren(...names.map((name) => text("img", "", {alt: name, title: name, "data-camera": name})));
}

async function refreshPicture(image, path) {
  // One request at a time per picture; a 204 (nothing rendered yet) keeps the last one.
  if (image.dataset.loading === "yes") return;
  image.dataset.loading = "yes";
  try {
    const headers = token ? {"X-Console-Token": token} : {};
    const response = await fetch(path, {headers, cache: "no-store"});
    if (response.status === 200) {
      const previous = image.src;
      image.src = URL.createObjectURL(await response.blob());
      if (previous.startsWith("blob:")) URL.revokeObjectURL(previous);
    }
  } catch (error) {
    // the run has ended or the server is gone: the stream says so
  } finally {
    image.dataset.loading = "";
  }
}

function refreshPictures() {
  if ($("cameras-on").checked) {
    for (const image of document.querySelectorAll("#cameras img")) {
      refreshPicture(image, `/api/camera/${image.dataset.camera}.jpg`);
    }
  }
  refreshPicture($("face"), "/api/face.png");
}

function addRecord(record) {
  if (!["cue", "human", "operator", "decision", "incident", "note"].includes(record.type)) return;
  const what = record.type === "cue" ? `${record.cue} ${record.text || record.expression || record.target || record.node}`
    : record.type === "operator" ? `${record.action}${record.text ? " " + record.text : ""}${record.option ? " " + record.option : ""}`
      + (record.refused ? ` (refused: ${record.refused})` : record.changed ? ` -> ${record.changed}` : "")
    : record.type === "decision" ? `${record.node}: ${record.state}${record.option ? " " + record.option + " (" + record.source + ")" : ""}`
    : record.type === "human" ? `${record.event} ${record.subject || ""}`
    : record.type === "incident" ? `${record.incident} ${record.subject}: ${record.detail}` : record.message;
  const source = record.source || (record.type === "operator" ? "operator" : "");
  const item = text("li", `${record.sim_time_s.toFixed(2)} s  ${record.type}: ${what}`, {"data-source": source, "data-type": record.type});
  const timeline = $("timeline");
  timeline.prepend(item);
  while (timeline.children.length > 200) timeline.lastChild.remove();
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(withToken(`${scheme}://${location.host}/api/stream`));
  socket.onopen = () => { $("link").textContent = "live"; $("link").dataset.status = "open"; };
  socket.onmessage = (message) => {
    const data = JSON.parse(message.data);
    if (data.type === "state") showState(data.state);
    else if (data.type === "records") data.records.forEach(addRecord);
    else if (data.type === "end") { $("link").textContent = "run ended"; $("link").dataset.status = "closed"; }
  };
  socket.onclose = () => {
    if ($("link").dataset.status !== "closed") { $("link").textContent = "disconnected"; $("link").dataset.status = "closed"; }
    clearInterval(framesTimer);
  };
}

for (const button of document.querySelectorAll("[data-action]")) {
  button.addEventListener("click", () => act({action: button.dataset.action}));
}
for (const button of document.querySelectorAll("[data-force]")) {
  button.addEventListener("click", () => { const node = $("node-choice").value; if (node) act({action: button.dataset.force, node}); });
}
$("say-form").addEventListener("submit", (event) => {
  event.preventDefault();
  const input = $("say-text");
  if (input.value.trim()) act({action: "say", text: input.value}).then((ok) => { if (ok) input.value = ""; });
});
$("expression").addEventListener("click", () => act({action: "expression", expression: $("expression-choice").value}));
$("look").addEventListener("click", () => act({action: "look_at", target: $("target-choice").value}));
framesTimer = setInterval(refreshPictures, 500);
connect();
