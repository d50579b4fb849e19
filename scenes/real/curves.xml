<!-- Thin geometry: hair-like B-spline curves and a linear-curve wire (their files in
     common/, found with `-a common` or relative to this file) over a ground plane under a
     spot light. Curves are tessellated into tubes (model/tessellate.py: curve_tubes).
     Written for shadowcheck (issue 15 corpus). -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="3.5, 3, 4.5" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="160"/>
            <integer name="height" value="120"/>
        </film>
    </sensor>

    <emitter type="spot" id="spot">
        <transform name="to_world">
            <lookat origin="-2, 5, 2" target="0, 0, 0" up="0, 0, 1"/>
        </transform>
        <float name="cutoff_angle" value="40"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>

    <shape type="bsplinecurve" id="hair">
        <string name="filename" value="hair.txt"/>
        <bsdf type="hair"/>
    </shape>

    <shape type="linearcurve" id="wire">
        <string name="filename" value="wire.txt"/>
    </shape>
</scene>
