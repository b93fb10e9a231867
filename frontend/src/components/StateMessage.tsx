import type {ReactNode} from 'react';

export type Tone = 'neutral' | 'info' | 'error';

export interface StateMessageProps {
  title: string;
  tone?: Tone;
  testId: string;
  icon?: ReactNode;
  children?: ReactNode;
  action?: {label: string; onClick: () => void};
}

const ICONS: Record<Tone, string> = {neutral: '○', info: '◔', error: '!'};

/** A centred card for empty, loading and error states. */
export function StateMessage({
  title,
  tone = 'neutral',
  testId,
  icon,
  children,
  action,
}: StateMessageProps) {
  return (
    <div className="state" data-testid={testId} role={tone === 'error' ? 'alert' : 'status'}>
      <div className={`state__card state__card--${tone}`}>
        <div className={`state__icon state__icon--${tone}`} aria-hidden="true">
          {icon ?? ICONS[tone]}
        </div>
        <h2 className="state__title">{title}</h2>
        {children ? <div className="state__body">{children}</div> : null}
        {action ? (
          <button type="button" className="btn" onClick={action.onClick}>
            {action.label}
          </button>
        ) : null}
      </div>
    </div>
  );
}

export function Spinner() {
  return <span className="spinner" aria-hidden="true" />;
}
