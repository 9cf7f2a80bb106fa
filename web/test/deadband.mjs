// The page's command deadband (src/deploy.js applyDeadband) on given commands, for tests/test_slow_commands.py
// to compare with vs_paper.deploy.apply_deadband: reads {cfg, commands: [[vx, vy, yaw], ...]} as JSON on stdin
// (cfg: a deploy.json), writes [{command, held}] as JSON on stdout.

import { applyDeadband, checkDeploy } from "../src/deploy.js";

const chunks = [];
for await (const c of process.stdin) chunks.push(c);
const { cfg, commands } = JSON.parse(Buffer.concat(chunks).toString("utf8"));
checkDeploy(cfg, "deploy.json");
process.stdout.write(JSON.stringify(commands.map((c) => applyDeadband(cfg, c))));
