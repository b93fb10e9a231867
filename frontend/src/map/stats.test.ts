import {describe, expect, it} from 'vitest';
import {GEO_TRACKS} from '../__fixtures__/tracks';
import {collectionToTrackSet} from './rows';
import {frameSize, scanlineStats, summaryFacts, summaryWarnings} from './stats';
import {trailLengthFor} from './TrackMap';

describe('scanline stats', () => {
  it('counts tracks and averages mean speeds per scanline', () => {
    const rows = collectionToTrackSet(GEO_TRACKS).rows;
    const stats = scanlineStats([...rows, {...rows[0]!, id: 'c3', meanSpeed: 36}]);
    expect(stats.map((s) => [s.id, s.count])).toEqual([
      ['EB-thru', 1],
      ['NB-thru', 2],
    ]);
    expect(stats[1]?.meanSpeed).toBeCloseTo(27);
    expect(scanlineStats([])).toEqual([]);
  });
});

describe('job summary', () => {
  const summary = {
    frames: 3600,
    fps: 29.97,
    width: 1920,
    height: 1080,
    processing_s: 84.2,
    vehicles: 62,
    per_scanline: {a: 1},
    georeferenced: true,
  };

  it('reads the frame size', () => {
    expect(frameSize(summary)).toEqual([1920, 1080]);
    expect(frameSize({width: 0, height: 3})).toBeNull();
    expect(frameSize(null)).toBeNull();
  });

  it('lists the known facts first', () => {
    expect(summaryFacts(summary)).toEqual([
      ['video', '1920×1080'],
      ['fps', '29.97'],
      ['frames', '3600'],
      ['processed in', '84.2 s'],
    ]);
    expect(summaryFacts(summary, 6)).toContainEqual(['vehicles', '62']);
    expect(summaryFacts(null)).toEqual([]);
  });

  it('reads the warnings and skips malformed ones', () => {
    const w = {
      warnings: [
        {scanline_id: 'EB-T1', code: 'coarse_entry', message: 'one pixel covers 0.57 m'},
        {scanline_id: 'x', code: 'y'},
        'not an object',
        {message: 'no scanline'},
      ],
    };
    expect(summaryWarnings(w)).toEqual([
      {scanline: 'EB-T1', code: 'coarse_entry', message: 'one pixel covers 0.57 m'},
      {scanline: '', code: '', message: 'no scanline'},
    ]);
    expect(summaryWarnings({warnings: 'nope'})).toEqual([]);
    expect(summaryWarnings(null)).toEqual([]);
  });
});

describe('replay', () => {
  it('scales the trail with the time span', () => {
    expect(trailLengthFor(0, 10)).toBe(3);
    expect(trailLengthFor(0, 100)).toBe(8);
    expect(trailLengthFor(0, 1000)).toBe(15);
  });
});
