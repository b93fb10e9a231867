export {};

declare global {
  interface Window {
    /** Set once the tracks layer of the selected job has rendered (for the e2e smoke test). */
    __SIMT_READY__?: {tracks: number; job: string; mode: 'geo' | 'pixel'};
  }
}
