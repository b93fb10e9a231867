import {PolygonLayer} from '@deck.gl/layers';
import type {Domain} from '../colors';
import {type HeatCell, type HeatMetric, heatColor} from '../heat';
import {NO_DEPTH_TEST} from './tracks';

export const HEAT_LAYER_ID = 'heat';

export interface HeatLayerOptions {
  metric: HeatMetric;
  domain: Domain;
}

/** The heatmap's cells as filled squares under the trajectories. Pickable for the tooltip. */
export function makeHeatLayer(cells: readonly HeatCell[], {metric, domain}: HeatLayerOptions) {
  return new PolygonLayer<HeatCell>({
    id: HEAT_LAYER_ID,
    data: cells as HeatCell[],
    getPolygon: (c) => c.polygon,
    getFillColor: (c) => heatColor(c, metric, domain),
    filled: true,
    stroked: false,
    pickable: true,
    autoHighlight: true,
    highlightColor: [255, 255, 255, 90],
    parameters: NO_DEPTH_TEST,
    updateTriggers: {getFillColor: [metric, domain[0], domain[1]]},
  });
}
