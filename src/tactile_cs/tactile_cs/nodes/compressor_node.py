"""compressor_node: takes the SBHE measurements y = Phi x of each tactile image.

What compressed-sensing skin hardware would report: subscribes ``tactile/image`` (N x N 32FC1),
publishes ``tactile/measurements`` (1 x m 32FC1, stamp copied from the image, frame_id =
``spec.fingerprint``) and the measurement spec JSON on ``tactile/measurement_spec`` (latched).
Names are relative to the node's namespace.
Changing ``m``/``seed``/``kind``/``block_size``/``resolution`` at runtime rebuilds Phi and
re-publishes the spec.

The ``chain_*`` parameters measure "as the skin hardware would" (``tactile_cs.core.chain``): taxel
and measurement noise, per-taxel gains, an ADC of ``chain_bits`` over +-``chain_full_scale`` N of
the analog sum, channels and rate. The spec then names the chain (a classifier refuses a model
trained through another one); the defaults are the ideal chain, whose output is ``Phi x`` and whose
spec is the one without a chain, bit for bit. Frame k since the last rebuild takes the chain's
noise draw k. Measurements whose sum exceeded the full scale are counted as ``saturated`` on
/diagnostics (``saturated_frames``: frames with at least one). Changing a chain parameter at
runtime rebuilds the chain and re-publishes the spec.

``reliable_input`` (startup only) makes the image input reliable + keep-all and the measurement
output keep-all: the lossless chain of ``replay --rate 0``.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from tactile_common.ros import topics
from tactile_common.ros.conversions import MessageError, image_cdr_to_array
from tactile_common.ros.diagnostics import DiagnosticsPublisher, DropCounter, warn_drop
from tactile_common.ros.middleware.fastdds import STALL_TIMEOUT_S, publish_waiting
from tactile_common.ros.node_main import run_node
from tactile_common.ros.params import (
    FORCE_LIMIT_PARAMS,
    INPUT_HEALTH_PARAMS,
    RELIABLE_INPUT_PARAM,
    Param,
    declare,
    force_limits_problem,
    install_validator,
)
from tactile_common.ros.qos import LOSSLESS_QOS
from tactile_common.ros.wire import ImageOut
from tactile_cs.core.chain import MAX_BITS, MAX_CHANNELS, ChainSpec, MeasurementChain
from tactile_cs.core.sbhe import make_operator
from tactile_cs.core.spec import KINDS, validate_parameters

INT_MAX = 2 ** 63 - 1
CHAIN_PARAMS = ('chain_bits', 'chain_full_scale', 'chain_sigma_x', 'chain_sigma_y',
                'chain_gain_sigma', 'chain_seed', 'chain_channels', 'chain_rate_hz')
OPERATOR_PARAMS = ('kind', 'm', 'block_size', 'seed', 'resolution') + CHAIN_PARAMS

PARAMS = (
    Param('m', 64, 'Number of measurements per frame (signal size), 1 <= m <= resolution^2.',
          range=(1, 2 ** 20)),
    Param('block_size', 32, 'SBHE block size B (power of two dividing resolution^2); must equal '
          'resolution^2 for the dense kinds.', range=(1, 2 ** 20)),
    Param('seed', 0, 'Seed of Phi (permutation and row selection).', range=(0, INT_MAX)),
    Param('kind', 'sbhe', 'Measurement operator.', choices=KINDS),
    Param('resolution', 64, 'Expected input image side N (n = N*N taxels).', range=(1, 1024)),
    Param('chain_bits', 0, 'Measurement chain: ADC bits per measurement; 0 = no ADC (analog '
          'values). Needs chain_full_scale.', range=(0, MAX_BITS)),
    Param('chain_full_scale', 0.0, 'Measurement chain: ADC input range +-this, newtons of the '
          'analog +-1 sum (an SBHE row of 32 taxels of at most 0.02 N sums to at most 0.64 N); '
          'larger sums saturate. 0 = infinite (only without an ADC).', range=(0.0, 1e9)),
    Param('chain_sigma_x', 0.0, 'Measurement chain: taxel noise standard deviation before the '
          'sum, newtons per taxel and frame.', range=(0.0, 1e9)),
    Param('chain_sigma_y', 0.0, 'Measurement chain: measurement noise standard deviation after '
          'the sum (amplifier, ADC input), newtons of the sum.', range=(0.0, 1e9)),
    Param('chain_gain_sigma', 0.0, 'Measurement chain: relative standard deviation of the '
          'per-taxel gains (one draw per skin).', range=(0.0, 1.0)),
    Param('chain_seed', 0, 'Measurement chain: seed of the gains and the noise draws.',
          range=(0, INT_MAX)),
    Param('chain_channels', 1, 'Measurement chain: channels digitising in parallel (timing '
          'only).', range=(1, MAX_CHANNELS)),
    Param('chain_rate_hz', 0.0, 'Measurement chain: measurements per second per channel (timing '
          'only); 0 = not modelled.', range=(0.0, 1e12)),
) + FORCE_LIMIT_PARAMS + INPUT_HEALTH_PARAMS + (RELIABLE_INPUT_PARAM,)


def chain_from_params(p: dict) -> ChainSpec:
    """The measurement chain of the ``chain_*`` parameters (0 = none for bits, full scale and
    rate); raises ValueError naming the field when they do not make a chain."""
    return ChainSpec(bits=p['chain_bits'] or None, full_scale=p['chain_full_scale'] or None,
                     sigma_x=p['chain_sigma_x'], sigma_y=p['chain_sigma_y'],
                     gain_sigma=p['chain_gain_sigma'], seed=p['chain_seed'],
                     channels=p['chain_channels'], rate_hz=p['chain_rate_hz'] or None)


def config_problem(p: dict) -> str | None:
    """Why the recipe in ``p`` cannot build an operator or the force limits are inconsistent."""
    reason = force_limits_problem(p)
    if reason:
        return reason
    n = p['resolution'] ** 2
    try:
        validate_parameters(p['kind'], n, p['m'], p['block_size'], p['seed'])
    except ValueError as exc:
        return f"invalid measurement recipe (resolution {p['resolution']} -> n = {n}): {exc}"
    try:
        chain_from_params(p)
    except ValueError as exc:
        return f'invalid measurement chain: {exc}'
    return None


class CompressorNode(Node):
    """One image in, one 1 x m measurement vector out."""

    def __init__(self, **kwargs):
        super().__init__('compressor_node', **kwargs)
        self.p = declare(self, PARAMS, cross_check=config_problem)
        self.counter = DropCounter()
        self.saturated = 0           # measurements whose analog sum exceeded the full scale
        self.saturated_frames = 0    # frames with at least one
        lossless = self.p['reliable_input']
        self._meas_pub = topics.MEASUREMENTS.publisher(self, LOSSLESS_QOS if lossless else None)
        self._meas_out = ImageOut(self._meas_pub)
        self._spec_pub = topics.MEASUREMENT_SPEC.publisher(self)
        self._image_topic = self.resolve_topic_name(topics.IMAGE.name)
        self._diag = DiagnosticsPublisher(self, self.counter,
                                          extra_fn=lambda: {'fingerprint': self.fingerprint,
                                                            'input': self._image_topic,
                                                            'output': self._meas_pub.topic_name,
                                                            'chain': self._chain_spec.describe(),
                                                            'saturated': self.saturated,
                                                            'saturated_frames':
                                                                self.saturated_frames})
        self._rebuild()
        # raw: the image is read straight from its CDR bytes (no message object)
        self._sub = topics.IMAGE.subscription(self, self._on_image,
                                              LOSSLESS_QOS if lossless else None, raw=True)
        install_validator(self, PARAMS, lambda: self.p, cross_check=config_problem)
        self.add_post_set_parameters_callback(self._on_params_set)

    def _rebuild(self):
        p = self.p
        n_side = p['resolution']
        self._op = make_operator(p['kind'], n=n_side * n_side, m=p['m'],
                                 block_size=p['block_size'], seed=p['seed'])
        self._shape = (n_side, n_side)
        self._chain_spec = chain_from_params(p)
        self._chain = None if self._chain_spec.is_ideal else MeasurementChain(self._chain_spec,
                                                                               self._op)
        self._frame = 0              # the chain's frame index (its noise draw)
        self.spec = self._op.spec.with_chain(self._chain_spec)
        self.fingerprint = self.spec.fingerprint
        self._diag.hardware_id = self.fingerprint
        self._spec_pub.publish(String(data=self.spec.to_json()))
        self.get_logger().info(
            f"{self._image_topic} ({n_side}x{n_side}) -> {self._meas_pub.topic_name} (1x{p['m']}, "
            f"{p['kind']} B={p['block_size']} seed={p['seed']}, frame_id {self.fingerprint}, "
            f"chain {self._chain_spec.describe()!r}); spec latched on {self._spec_pub.topic_name}")

    def _on_params_set(self, parameters):
        changed = False
        for param in parameters:
            if param.name in self.p:
                self.p[param.name] = param.value
                changed = changed or param.name in OPERATOR_PARAMS
        if changed:
            self._rebuild()

    def _on_image(self, cdr: bytes):
        self.counter.received += 1
        p = self.p
        try:
            image, x = image_cdr_to_array(cdr, self._shape,
                                          value_range=(p['min_force'], p['max_force']))
            if self._chain is None:
                y = self._op.apply(x.reshape(-1))
            else:
                out = self._chain.measure(x.reshape(-1), first_frame=self._frame)
                self._frame += 1
                y = out.y.astype(np.float32)
                clipped = int(np.count_nonzero(out.clipped))
                if clipped:
                    self.saturated += clipped
                    self.saturated_frames += 1
        except (MessageError, ValueError) as exc:
            warn_drop(self.get_logger(), self.counter, self._sub.topic_name, exc)
            return
        out = self._meas_out.serialize(y.reshape(1, -1), image.sec, image.nanosec,
                                       self.fingerprint)
        if p['reliable_input']:
            if not publish_waiting(self._meas_pub, out):
                count = self.counter.drop('output_stalled')
                self.get_logger().warning(
                    f'{self._meas_pub.topic_name}: reliable subscribers stopped acknowledging for '
                    f'{STALL_TIMEOUT_S:g} s; measurement dropped ({count} so far)',
                    throttle_duration_sec=5.0)
                return
        else:
            self._meas_pub.publish(out)
        self.counter.published += 1


def main(args=None):
    return run_node(lambda: CompressorNode(), 'compressor_node', args, params=PARAMS)


if __name__ == '__main__':
    sys.exit(main())
