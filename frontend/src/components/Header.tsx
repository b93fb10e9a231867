import {api} from '../api/client';
import type {Health} from '../api/types';
import {useResource} from '../hooks/useResource';

function healthLabel(health: Health | undefined, error: Error | null): [string, string] {
  if (error) return ['down', 'API unreachable'];
  if (!health) return ['unknown', 'Checking API…'];
  if (health.status === 'ok' && health.db && health.broker) return ['ok', 'API online'];
  const parts = [!health.db && 'database', !health.broker && 'broker'].filter(Boolean);
  return ['degraded', parts.length ? `Degraded: ${parts.join(', ')} down` : health.status];
}

export function Header() {
  const health = useResource('health', (signal) => api.health(signal), {
    pollMs: (_d, err) => (err ? 5000 : 15000),
  });
  const [tone, label] = healthLabel(health.data, health.error);
  return (
    <header className="header" data-testid="header">
      <div className="brand">
        <svg className="brand__mark" viewBox="0 0 32 32" aria-hidden="true">
          <rect x="1" y="1" width="30" height="30" rx="7" fill="#15202c" stroke="#2a3a4d" />
          <path d="M16 4v24M4 16h24" stroke="#2f4257" strokeWidth="3" />
          <path
            d="M6 22c6-1 8-4 10-8s5-7 10-8"
            fill="none"
            stroke="#fdc830"
            strokeWidth="2.4"
            strokeLinecap="round"
          />
          <path
            d="M6 11c5 1 9 3 12 7s5 6 8 7"
            fill="none"
            stroke="#26c6b2"
            strokeWidth="2.4"
            strokeLinecap="round"
          />
        </svg>
        <div className="brand__text">
          <span className="brand__name">SIMT</span>
          <span className="brand__tagline">Smart Intersection Mobility Testbed</span>
        </div>
      </div>
      <nav className="header__nav">
        <span className={`health health--${tone}`} data-testid="api-health" title={label}>
          <span className="health__dot" aria-hidden="true" />
          {label}
        </span>
        <a className="header__link" href="/docs" target="_blank" rel="noreferrer">
          API docs
        </a>
      </nav>
    </header>
  );
}
