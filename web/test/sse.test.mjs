// The page's Server-Sent Events parser (web/src/api.js) on streams cut at every byte: the
// DCM's chunks need not end at line or event boundaries.
//   node web/test/sse.test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { sse_parser } from '../src/api.js';

function parse(chunks) {
  const events = [];
  let beats = 0;
  const p = new sse_parser((name, data) => events.push([name, data]), () => beats++);
  for (const c of chunks) p.push(c);
  return { events, beats };
}

const stream = 'event: update\ndata: {"seq":1,"changed":["fleet"]}\n\n' +
  ': heartbeat\n\n' +
  'event: update\r\ndata: {"seq":2,\r\ndata: "changed":[]}\r\n\r\n' +
  'data:no space\rid: 7\r\r' +
  'event: update\ndata: {"seq":3}\n';  // no blank line yet: not dispatched

const expected = [
  ['update', '{"seq":1,"changed":["fleet"]}'],
  ['update', '{"seq":2,\n"changed":[]}'],
  ['message', 'no space'],
];

test('a whole stream at once', () => {
  const { events, beats } = parse([stream]);
  assert.deepEqual(events, expected);
  assert.equal(beats, 1);
});

test('the same stream cut at every position gives the same events', () => {
  for (let i = 0; i <= stream.length; ++i) {
    const { events, beats } = parse([stream.slice(0, i), stream.slice(i)]);
    assert.deepEqual(events, expected, `cut at ${i}`);
    assert.equal(beats, 1, `cut at ${i}`);
  }
});

test('one character at a time, with empty chunks between', () => {
  const { events } = parse([...stream].flatMap((c) => [c, '']));
  assert.deepEqual(events, expected);
});

test('the event is dispatched at its blank line, not before', () => {
  const { events } = parse([stream, '\n']);
  assert.deepEqual(events, [...expected, ['update', '{"seq":3}']]);
});
