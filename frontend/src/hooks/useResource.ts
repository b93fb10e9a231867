import {useCallback, useEffect, useRef, useState} from 'react';

export interface Resource<T> {
  data: T | undefined;
  error: Error | null;
  /** true until the first response (or error) for the current key */
  loading: boolean;
  /** time of the last successful response */
  updatedAt: number | null;
  reload: () => void;
}

export interface ResourceOptions<T> {
  /**
   * Delay before the next fetch, computed from the latest data and error; null stops polling.
   * Called after every response, so polling can speed up while jobs are running.
   */
  pollMs?: (data: T | undefined, error: Error | null) => number | null;
}

/**
 * Fetch `load` whenever `key` changes (null: do nothing) and optionally poll it. Previous data is
 * kept while refetching the same key, so polling never flickers; a new key starts empty.
 */
export function useResource<T>(
  key: string | null,
  load: (signal: AbortSignal) => Promise<T>,
  {pollMs}: ResourceOptions<T> = {},
): Resource<T> {
  const [state, setState] = useState<{
    key: string | null;
    data: T | undefined;
    error: Error | null;
    updatedAt: number | null;
  }>({key, data: undefined, error: null, updatedAt: null});
  const [nonce, setNonce] = useState(0);
  const loadRef = useRef(load);
  const pollRef = useRef(pollMs);
  loadRef.current = load;
  pollRef.current = pollMs;

  // biome-ignore lint/correctness/useExhaustiveDependencies: nonce re-runs the effect on reload()
  useEffect(() => {
    if (key === null) {
      setState({key, data: undefined, error: null, updatedAt: null});
      return;
    }
    setState((s) => (s.key === key ? s : {key, data: undefined, error: null, updatedAt: null}));
    let cancelled = false;
    let timer: ReturnType<typeof setTimeout> | undefined;
    let controller: AbortController | undefined;

    const run = async () => {
      controller = new AbortController();
      let data: T | undefined;
      let error: Error | null = null;
      try {
        data = await loadRef.current(controller.signal);
      } catch (err) {
        if (cancelled) return;
        error = err instanceof Error ? err : new Error(String(err));
      }
      if (cancelled) return;
      setState((s) =>
        error
          ? {key, data: s.key === key ? s.data : undefined, error, updatedAt: s.updatedAt}
          : {key, data, error: null, updatedAt: Date.now()},
      );
      const next = pollRef.current?.(data, error);
      if (next !== null && next !== undefined) timer = setTimeout(run, next);
    };
    void run();
    return () => {
      cancelled = true;
      controller?.abort();
      if (timer) clearTimeout(timer);
    };
  }, [key, nonce]);

  const reload = useCallback(() => setNonce((n) => n + 1), []);
  const current = state.key === key;
  return {
    data: current ? state.data : undefined,
    error: current ? state.error : null,
    loading: key !== null && (!current || (state.data === undefined && state.error === null)),
    updatedAt: current ? state.updatedAt : null,
    reload,
  };
}
