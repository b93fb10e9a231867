import {type RefObject, useEffect, useState} from 'react';

/** The content-box size of an element, updated by a ResizeObserver. */
export function useElementSize(ref: RefObject<HTMLElement | null>): {
  width: number;
  height: number;
} {
  const [size, setSize] = useState({width: 0, height: 0});
  useEffect(() => {
    const el = ref.current;
    if (!el) return;
    const update = () => {
      const rect = el.getBoundingClientRect();
      setSize((s) =>
        s.width === Math.round(rect.width) && s.height === Math.round(rect.height)
          ? s
          : {width: Math.round(rect.width), height: Math.round(rect.height)},
      );
    };
    update();
    const observer = new ResizeObserver(update);
    observer.observe(el);
    return () => observer.disconnect();
  }, [ref]);
  return size;
}
