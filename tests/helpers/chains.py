"""In-process nodes of the classification chain, started the way the ROS-tier tests need them."""

from __future__ import annotations


def params(**kw):
    """``parameter_overrides`` for a node: ``params(rate_hz=50.0)``."""
    from rclpy.parameter import Parameter
    return [Parameter(k, value=v) for k, v in kw.items()]


def start_compressor_and_classifier(graph, model_file, **overrides):
    """A compressor and a classifier of ``model_file`` (with parameter ``overrides``) on
    ``graph`` (a helpers.graph.RosGraph), once the classifier has accepted the spec and the
    compressor sees it; returns the classifier."""
    from tactile_classify.nodes.classifier_node import ClassifierNode
    from tactile_cs.nodes.compressor_node import CompressorNode
    comp = graph.add(CompressorNode(context=graph.ctx))
    clf = graph.add(ClassifierNode(context=graph.ctx,
                                   parameter_overrides=params(model_path=model_file, **overrides)))
    graph.spin_until(lambda: clf.spec_state == 'matched'
                     and comp._meas_pub.get_subscription_count() >= 1, 10.0,
                     'the classifier to accept the spec')
    return clf
